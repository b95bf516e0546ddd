"""The board's calibration record (board/calrec.h) from the host side: encode, decode, Intel hex.

The record holds eq. (3)'s per-channel slope [N/code] and intercept [N] of the five PSF channels and the
tendon excursion per encoder count [m]; the firmware reads it from its own flash sector at CALREC_ADDR
(section .calib of board/teensy41.ld) at init and refuses to drive without a valid one. Layout and CRC
(CRC-32 of zlib) as documented in calrec.h; this module is the writer a calibration run uses, and the
tests' independent reference for the C parser. No numpy, no pybullet.

    python -m firmware_port.board.calrec --slope 0.066 --intercept -1.0 --mpc 4.547e-6 -o cal.hex
"""

from __future__ import annotations

import argparse
import math
import struct
import zlib
from typing import Sequence, Tuple

MAGIC = 0x43465350  # "PSFC"
VERSION = 1
CHANNELS = 5
BYTES = 56
ADDR = 0x607BF000  # CALREC_ADDR: the 4 KB sector below the Teensy 4.1's EEPROM / recovery area
_BODY = struct.Struct("<IHH5f5ff")  # magic, version, length, slope[5], intercept[5], metres_per_count


def encode(slope: Sequence[float], intercept: Sequence[float], metres_per_count: float,
           version: int = VERSION) -> bytes:
    """The 56-byte record. slope, intercept: 5 values each (N/code, N); metres_per_count in m.

    Raises ValueError for values the firmware would refuse (slope <= 0, a non-finite value,
    metres_per_count <= 0), so a bad calibration is caught on the host, not at the board's boot."""
    if len(slope) != CHANNELS or len(intercept) != CHANNELS:
        raise ValueError(f"slope and intercept need {CHANNELS} values each, got {len(slope)}, {len(intercept)}")
    vals = list(slope) + list(intercept) + [metres_per_count]
    if not all(math.isfinite(v) for v in vals) or min(slope) <= 0 or metres_per_count <= 0:
        raise ValueError("slopes and metres_per_count must be finite and > 0, intercepts finite")
    body = _BODY.pack(MAGIC, version, BYTES, *vals)
    return body + struct.pack("<I", zlib.crc32(body))


def decode(record: bytes) -> Tuple[Tuple[float, ...], Tuple[float, ...], float]:
    """(slope[5], intercept[5], metres_per_count) of a record that passes every check of calrec_parse."""
    if len(record) < BYTES:
        raise ValueError(f"a record is {BYTES} bytes, got {len(record)}")
    magic, version, length, *vals = _BODY.unpack_from(record)
    if magic != MAGIC or version != VERSION or length != BYTES:
        raise ValueError(f"not a version-{VERSION} record (magic 0x{magic:08x}, version {version}, length {length})")
    if struct.unpack_from("<I", record, BYTES - 4)[0] != zlib.crc32(record[:BYTES - 4]):
        raise ValueError("CRC mismatch")
    return tuple(vals[:CHANNELS]), tuple(vals[CHANNELS:2 * CHANNELS]), vals[-1]


def ihex(record: bytes, addr: int = ADDR) -> str:
    """Intel hex of the record at addr (extended linear address record, 16-byte data records, EOF)."""
    def line(kind: int, offset: int, data: bytes) -> str:
        raw = bytes([len(data), offset >> 8, offset & 0xFF, kind]) + data
        return ":" + raw.hex().upper() + f"{(-sum(raw)) & 0xFF:02X}"
    out = [line(4, 0, struct.pack(">H", addr >> 16))]
    for i in range(0, len(record), 16):
        out.append(line(0, (addr + i) & 0xFFFF, record[i:i + 16]))
    out.append(line(1, 0, b""))
    return "\n".join(out) + "\n"


def main(argv: Sequence[str] | None = None) -> None:
    """Command line: one slope/intercept for every channel (or five of each) and metres per count."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--slope", type=float, nargs="+", required=True)
    ap.add_argument("--intercept", type=float, nargs="+", required=True)
    ap.add_argument("--mpc", type=float, required=True, help="tendon excursion per encoder count [m]")
    ap.add_argument("-o", "--out", required=True)
    a = ap.parse_args(argv)
    s = a.slope * CHANNELS if len(a.slope) == 1 else a.slope
    c = a.intercept * CHANNELS if len(a.intercept) == 1 else a.intercept
    with open(a.out, "w") as f:
        f.write(ihex(encode(s, c, a.mpc)))


if __name__ == "__main__":
    main()
