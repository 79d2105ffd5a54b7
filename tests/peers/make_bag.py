"""Writes rosbag2 bags of a tone with the independent `rosbags` package (PyPI), in either
storage, as each audio message type the stimulus node reads:

  drivers   audio_common_msgs/msg/AudioDataStamped (ros-drivers: uint8[] data) + AudioInfo
  plain     audio_common_msgs/msg/AudioData (ros-drivers, unstamped) + AudioInfo
  typed     audio_common_msgs/msg/AudioStamped (the typed variant: int16_data, float32_data, ...)
  stapes    corti_msgs/msg/StapesMotion (VELOCITY, 1e-4 (m/s)/Pa times the pressure)

Channel c of the sound is  p_c[n] = amplitude * sin(2 pi f_c n / rate)  in Pa (full scale 1 Pa
for integer formats), sent in chunks of `--chunk` frames, one message each.

    python3 make_bag.py OUT --storage mcap|sqlite3 --type drivers --format S16LE --rate 48000 \
        --freqs 1000,3000 --seconds 0.06 [--no-info] [--coding mp3] [--package PATH] [--from-wav F]
"""

import argparse
import math
import pathlib

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

DRIVERS = {
    "audio_common_msgs/msg/AudioData": "uint8[] data\n",
    "audio_common_msgs/msg/AudioInfo": "uint8 channels\nuint32 sample_rate\nstring sample_format\n"
                                       "uint32 bitrate\nstring coding_format\n",
    "audio_common_msgs/msg/AudioDataStamped": "std_msgs/Header header\naudio_common_msgs/AudioData audio\n",
}
TYPED = {
    "audio_common_msgs/msg/AudioData": "float32[] float32_data\nint32[] int32_data\nint16[] int16_data\n"
                                       "int8[] int8_data\nuint8[] uint8_data\n",
    "audio_common_msgs/msg/AudioInfo": "int32 format\nint32 channels\nint32 rate\nint32 chunk\n",
    "audio_common_msgs/msg/Audio": "audio_common_msgs/AudioData audio\naudio_common_msgs/AudioInfo info\n",
    "audio_common_msgs/msg/AudioStamped": "std_msgs/Header header\naudio_common_msgs/Audio audio\n",
}


def main():
    p = argparse.ArgumentParser()
    p.add_argument("out")
    p.add_argument("--storage", choices=["mcap", "sqlite3"], default="mcap")
    p.add_argument("--type", choices=["drivers", "plain", "typed", "stapes"], default="drivers")
    p.add_argument("--format", choices=["S16LE", "S32LE", "F32LE"], default="S16LE")
    p.add_argument("--rate", type=int, default=48000)
    p.add_argument("--freqs", default="1000")
    p.add_argument("--amplitude", type=float, default=0.5)
    p.add_argument("--seconds", type=float, default=0.06)
    p.add_argument("--chunk", type=int, default=480)
    p.add_argument("--no-info", action="store_true")
    p.add_argument("--coding", default="wave")
    p.add_argument("--info-channels", type=int, help="the channel count the info says (default: the true one)")
    p.add_argument("--package", default=str(pathlib.Path(__file__).parents[2] / "msgs/ros/corti_msgs"))
    p.add_argument("--from-wav", help="record this 16-bit WAV file instead of a tone (its rate and channels)")
    a = p.parse_args()

    if a.from_wav:
        import wave
        with wave.open(a.from_wav, "rb") as wav:
            if wav.getsampwidth() != 2:
                raise SystemExit("--from-wav takes 16-bit PCM")
            a.rate, channels = wav.getframerate(), wav.getnchannels()
            pcm = np.frombuffer(wav.readframes(wav.getnframes()), dtype="<i2").reshape(-1, channels)
        sound = pcm.astype(np.float64) / 32767  # what --format S16LE writes back exactly
        freqs, n = [0.0] * channels, len(sound)
    else:
        freqs = [float(f) for f in a.freqs.split(",")]
        n = int(round(a.seconds * a.rate))
        t = np.arange(n) / a.rate
        sound = np.stack([a.amplitude * np.sin(2 * math.pi * f * t) for f in freqs], axis=1)  # (n, channels)

    store = get_typestore(Stores.ROS2_HUMBLE)
    defs = {"drivers": DRIVERS, "plain": DRIVERS, "typed": TYPED, "stapes": {}}[a.type]
    types = {}
    for name, text in defs.items():
        types.update(get_types_from_msg(text, name))
    if a.type == "stapes":
        text = (pathlib.Path(a.package) / "msg/StapesMotion.msg").read_text()
        types.update(get_types_from_msg(text, "corti_msgs/msg/StapesMotion"))
    store.register(types)
    T = store.types

    version, plugin = (9, StoragePlugin.MCAP) if a.storage == "mcap" else (8, StoragePlugin.SQLITE3)
    with Writer(a.out, version=version, storage_plugin=plugin) as w:
        def header(k):
            sec, rem = divmod(k * 1_000_000_000 // a.rate, 1_000_000_000)
            return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=rem), frame_id="mic")

        if a.type in ("drivers", "plain"):
            mtype = "audio_common_msgs/msg/AudioDataStamped" if a.type == "drivers" else "audio_common_msgs/msg/AudioData"
            conn = w.add_connection("/audio/audio", mtype, typestore=store)
            if not a.no_info:
                info_conn = w.add_connection("/audio/audio_info", "audio_common_msgs/msg/AudioInfo", typestore=store)
                said = len(freqs) if a.info_channels is None else a.info_channels
                info = T["audio_common_msgs/msg/AudioInfo"](channels=said, sample_rate=a.rate,
                                                            sample_format=a.format, bitrate=0, coding_format=a.coding)
                w.write(info_conn, 0, store.serialize_cdr(info, "audio_common_msgs/msg/AudioInfo"))
            for k in range(0, n, a.chunk):
                block = sound[k:k + a.chunk]
                if a.format == "S16LE":
                    raw = np.round(block * 32767).astype("<i2").tobytes()
                elif a.format == "S32LE":
                    raw = np.round(block * 2147483647).astype("<i4").tobytes()
                else:
                    raw = block.astype("<f4").tobytes()
                data = T["audio_common_msgs/msg/AudioData"](data=np.frombuffer(raw, dtype=np.uint8))
                msg = T[mtype](header=header(k), audio=data) if a.type == "drivers" else data
                w.write(conn, 1 + k * 1_000_000_000 // a.rate, store.serialize_cdr(msg, mtype))
        elif a.type == "typed":
            mtype = "audio_common_msgs/msg/AudioStamped"
            conn = w.add_connection("/audio", mtype, typestore=store)
            empty = {k: np.array([], dtype=d) for k, d in (("float32_data", np.float32), ("int32_data", np.int32),
                                                            ("int16_data", np.int16), ("int8_data", np.int8),
                                                            ("uint8_data", np.uint8))}
            for k in range(0, n, a.chunk):
                block = sound[k:k + a.chunk]
                arrays = dict(empty)
                arrays["int16_data"] = np.round(block.reshape(-1) * 32767).astype(np.int16)
                data = T["audio_common_msgs/msg/AudioData"](**arrays)
                said = len(freqs) if a.info_channels is None else a.info_channels
                info = T["audio_common_msgs/msg/AudioInfo"](format=8, channels=said, rate=a.rate, chunk=len(block))
                msg = T[mtype](header=header(k), audio=T["audio_common_msgs/msg/Audio"](audio=data, info=info))
                w.write(conn, 1 + k * 1_000_000_000 // a.rate, store.serialize_cdr(msg, mtype))
        else:
            mtype = "corti_msgs/msg/StapesMotion"
            conn = w.add_connection("/stapes_motion", mtype, typestore=store)
            for k in range(0, n, a.chunk):
                block = sound[k:k + a.chunk, 0] * 1e-4
                msg = T[mtype](header=header(k), stream_id=1, first_sample_index=k, sample_rate=float(a.rate),
                               quantity=1, end_of_stream=k + a.chunk >= n, samples=block.astype(np.float64))
                w.write(conn, 1 + k * 1_000_000_000 // a.rate, store.serialize_cdr(msg, mtype))


if __name__ == "__main__":
    main()
