"""CRC-16 with the CCITT polynomial, reflected (0x8408): the board link's frame check.

The byte-wise update is avr-libc's `_crc_ccitt_update`, so the firmware uses the library routine
and both sides agree bit for bit.  Two starting values are in use:
- 0x0000 (CRC-16/KERMIT, check("123456789") = 0x2189): the board frame check, run over the COBS
  bytes of a frame (docs/board-link.md says why);
- 0xFFFF (CRC-16/MCRF4XX, check = 0x6F91): the framing of firmware before the wire CRC (read
  only to identify such a board) and the firmware's EEPROM records.
Neither has a final XOR.  A 256-entry table makes the host side ~8x faster than the bitwise
update, which matters on MicroPython.
"""

import sys
from array import array


def _crc_ccitt_update(crc, byte):
    # The avr-libc formulation; masks stand in for the C uint8 casts.
    byte ^= crc & 0xFF
    byte = (byte ^ (byte << 4)) & 0xFF
    return (((byte << 8) | (crc >> 8)) ^ (byte >> 4) ^ (byte << 3)) & 0xFFFF


_TABLE = [_crc_ccitt_update(0, b) for b in range(256)]
if sys.implementation.name == "micropython":
    # 512 bytes instead of a 2 KB list of words in a board's heap; its ints are small (unboxed)
    # there, while CPython would box each one read from an array, so it keeps the list.
    _TABLE = array("H", _TABLE)

CRC16_INIT = 0xFFFF  # CRC-16/MCRF4XX
FRAME_CRC_INIT = 0x0000  # CRC-16/KERMIT


def crc16(data, crc=CRC16_INIT):
    """CRC-16 of `data` (bytes-like) from register `crc` (default: CRC-16/MCRF4XX)."""
    table = _TABLE
    for b in data:
        crc = (crc >> 8) ^ table[(crc ^ b) & 0xFF]
    return crc
