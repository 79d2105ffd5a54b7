"""Writes test WAV files with Python's own `wave` module (PCM) or a hand-built IEEE-float
header, independent of the Rust reader. Channel c carries a sine of frequency freqs[c]:
    x_c[n] = amplitude * sin(2 pi f_c n / rate)
Integer formats store round(x * (2^(bits-1) - 1)); float32 stores x (pascals).

    python3 make_wav.py OUT.wav --rate 44100 --freqs 1000,3000 --amplitude 0.5 --seconds 0.2 --format s16
"""

import argparse
import math
import struct
import wave


def samples(rate, freqs, amplitude, seconds):
    n = int(round(seconds * rate))
    return [[amplitude * math.sin(2 * math.pi * f * i / rate) for f in freqs] for i in range(n)]


def write_pcm(path, rate, frames, bits):
    width = bits // 8
    full = 2 ** (bits - 1) - 1
    out = bytearray()
    for frame in frames:
        for x in frame:
            v = int(round(x * full))
            if bits == 8:
                out += struct.pack("<B", v + 128)  # 8-bit WAV is unsigned
            else:
                out += v.to_bytes(width, "little", signed=True)
    with wave.open(path, "wb") as w:
        w.setnchannels(len(frames[0]))
        w.setsampwidth(width)
        w.setframerate(rate)
        w.writeframes(bytes(out))


def write_float(path, rate, frames):
    channels = len(frames[0])
    data = b"".join(struct.pack("<%df" % channels, *frame) for frame in frames)
    fmt = struct.pack("<HHIIHH", 3, channels, rate, rate * 4 * channels, 4 * channels, 32)
    body = b"WAVE" + b"fmt " + struct.pack("<I", len(fmt)) + fmt + b"data" + struct.pack("<I", len(data)) + data
    with open(path, "wb") as f:
        f.write(b"RIFF" + struct.pack("<I", len(body)) + body)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("out")
    p.add_argument("--rate", type=int, default=44100)
    p.add_argument("--freqs", default="1000")
    p.add_argument("--amplitude", type=float, default=0.5)
    p.add_argument("--seconds", type=float, default=0.1)
    p.add_argument("--format", choices=["u8", "s16", "s24", "s32", "f32"], default="s16")
    p.add_argument("--truncate", type=int, default=0, help="cut this many bytes off the end")
    a = p.parse_args()
    frames = samples(a.rate, [float(f) for f in a.freqs.split(",")], a.amplitude, a.seconds)
    if a.format == "f32":
        write_float(a.out, a.rate, frames)
    else:
        write_pcm(a.out, a.rate, frames, {"u8": 8, "s16": 16, "s24": 24, "s32": 32}[a.format])
    if a.truncate:
        with open(a.out, "rb+") as f:
            f.seek(0, 2)
            f.truncate(f.tell() - a.truncate)


if __name__ == "__main__":
    main()
