"""Sets the uncompressed-data CRC of every chunk of an MCAP file (in place), as a writer that
checksums its chunks would: `good` writes the true CRC-32 of the chunk's records, `bad` one
that differs in one bit, as if the records changed after writing.

Usage: set_mcap_crc.py FILE.mcap good|bad

Only uncompressed chunks (the rosbags writer's default) are handled; the script fails on others.
"""

import struct
import sys
import zlib


def main():
    path, mode = sys.argv[1], sys.argv[2]
    b = bytearray(open(path, "rb").read())
    pos, chunks = 8, 0
    while pos + 9 <= len(b):
        op = b[pos]
        length = struct.unpack_from("<Q", b, pos + 1)[0]
        body = pos + 9
        if op == 0x06:
            crc_at = body + 24
            n = struct.unpack_from("<I", b, crc_at + 4)[0]
            compression = bytes(b[crc_at + 8:crc_at + 8 + n])
            if compression:
                raise SystemExit(f"chunk at {pos} is compressed ({compression!r})")
            rec_len_at = crc_at + 8 + n
            rec_len = struct.unpack_from("<Q", b, rec_len_at)[0]
            records = bytes(b[rec_len_at + 8:rec_len_at + 8 + rec_len])
            crc = zlib.crc32(records) & 0xFFFFFFFF
            struct.pack_into("<I", b, crc_at, crc if mode == "good" else crc ^ 1)
            chunks += 1
        if op == 0x0F:
            break
        pos = body + length
    if chunks == 0:
        raise SystemExit("no chunk found")
    open(path, "wb").write(b)


if __name__ == "__main__":
    main()
