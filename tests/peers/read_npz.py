"""Reads a `corti simulate --save FILE.npz` archive with NumPy (independent of the Rust
writer) and prints one JSON object: each array's shape and dtype, and the figures the CLI
test checks: where the RL envelope of the last 10 frames peaks, the CF channel's rates, and
the largest pressure played.

    python3 read_npz.py FILE.npz
"""

import json
import sys

import numpy as np


def main():
    d = np.load(sys.argv[1])
    out = {"arrays": {k: {"shape": list(d[k].shape), "dtype": str(d[k].dtype)} for k in d.files}}
    late = d["rl_envelope_m"][-10:].mean(axis=0)
    peak = int(late.argmax())
    out["envelope_peak_place_m"] = float(d["place_m"][peak])
    out["envelope_peak_cf_hz"] = float(d["cf_hz"][peak])
    out["envelope_peak_m"] = float(late[peak])
    rates = d["rate_hsr_per_s"][-2:].mean(axis=0)
    nearest = int(np.abs(d["channel_place_m"] - d["place_m"][peak]).argmin())
    out["hsr_at_peak_per_s"] = float(rates[nearest])
    out["hsr_median_per_s"] = float(np.median(rates))
    out["input_peak_pa"] = float(np.abs(d["input_pa"]).max())
    out["sample_rate_hz"] = float(d["sample_rate_hz"])
    out["time_monotone"] = bool(np.all(np.diff(d["time_s"]) > 0))
    print(json.dumps(out))


if __name__ == "__main__":
    main()
