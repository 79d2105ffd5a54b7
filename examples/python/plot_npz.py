"""Plots what `corti simulate ... --save run.npz` saved: the RL envelope in dB re its maximum
over time and place (CF on the right), the high-spontaneous fibres' rates, and the sound
played.

    corti simulate --wav speech.wav --save run.npz
    python3 examples/python/plot_npz.py run.npz run.png

Needs numpy and matplotlib (pip install numpy matplotlib). The arrays carry their units in
their names: `time_s`, `place_m`, `cf_hz`, `rl_envelope_m` and `bm_envelope_m` (frames x
segments, m), `neural_time_s`, `channel_place_m`, `channel_cf_hz`, `rate_hsr_per_s`,
`rate_msr_per_s`, `rate_lsr_per_s` (frames x channels, spikes/s), `input_pa` (Pa, one value
per model step) and `sample_rate_hz`.
"""

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def main():
    d = np.load(sys.argv[1])
    out = sys.argv[2] if len(sys.argv) > 2 else "corti_npz.png"
    env = d["rl_envelope_m"]
    db = 20 * np.log10(np.maximum(env / env.max(), 1e-3))
    t, x = d["time_s"], d["place_m"] * 1e3
    fig, ax = plt.subplots(3, 1, figsize=(11, 10), height_ratios=[3, 3, 1], constrained_layout=True)
    im = ax[0].pcolormesh(t, x, db.T, shading="nearest", cmap="viridis", vmin=-60, vmax=0)
    ax[0].set(ylabel="place from the base (mm)", title="RL displacement envelope")
    ax[0].invert_yaxis()
    fig.colorbar(im, ax=ax[0], label="dB re maximum")
    cf = ax[0].secondary_yaxis(
        "right", functions=(lambda mm: np.interp(mm, x, d["cf_hz"]), lambda f: np.interp(f, d["cf_hz"][::-1], x[::-1]))
    )
    ticks = [f for f in (50, 100, 200, 500, 1000, 2000, 5000, 10000, 20000) if d["cf_hz"].min() <= f <= d["cf_hz"].max()]
    cf.set_yticks(ticks, [f"{f // 1000}k" if f >= 1000 else str(f) for f in ticks])
    cf.set_ylabel("CF (Hz)")
    rates = d["rate_hsr_per_s"]
    im = ax[1].pcolormesh(d["neural_time_s"], d["channel_place_m"] * 1e3, rates.T, shading="nearest", cmap="viridis")
    ax[1].set(ylabel="place from the base (mm)", title="high-spontaneous fibres")
    ax[1].invert_yaxis()
    fig.colorbar(im, ax=ax[1], label="rate (spikes/s)")
    p = d["input_pa"]
    ax[2].plot(np.arange(p.size) / float(d["sample_rate_hz"]), p, lw=0.5)
    ax[2].set(xlabel="time (s)", ylabel="pressure (Pa)", title="sound played")
    fig.savefig(out, dpi=100)
    print(out)


if __name__ == "__main__":
    main()
