"""Frame lengths: CAN bit by bit (identifier, control, data, CRC-15, stuffing), Ethernet bytes on
the wire, and fragmentation of a message into frames.

A classical CAN data frame (ISO 11898-1) is SOF, the arbitration and control fields, 0-8 data
bytes, a 15-bit CRC, then 13 bits never stuffed: CRC delimiter, ACK slot and delimiter, 7 bits
of end of frame, 3 of intermission. The stuffable region, SOF to the CRC's last bit, is 34 + 8n
bits with an 11-bit identifier (SOF, 11 id, RTR, IDE, r0, 4 DLC) and 54 + 8n with a 29-bit one
(SOF, 11 id, SRR, IDE, 18 id, RTR, r1, r0, 4 DLC). After five equal bits the sender inserts one
of the other value, and that bit counts towards the next run: at most floor((L - 1) / 4) stuff
bits in L bits. Totals: 47 + 8n unstuffed and 55 + 10n at worst (11-bit); 67 + 8n and 80 + 10n
(29-bit).
"""

from __future__ import annotations

CAN_TAIL = 13                      # CRC delimiter, ACK slot + delimiter, EOF 7, intermission 3
CAN_DATA_MAX = 8
CRC15_POLY = 0x4599                # x^15 + x^14 + x^10 + x^8 + x^7 + x^4 + x^3 + 1


def can_header(ident: int, id_bits: int, dlc: int) -> tuple[int, int]:
    """(bits as an integer, their count) from SOF to the DLC, MSB first; dominant = 0."""
    if id_bits == 11:
        # SOF 0, id, RTR 0, IDE 0, r0 0, DLC
        return (ident << 7) | dlc, 19
    base, ext = ident >> 18, ident & 0x3FFFF
    # SOF 0, base id, SRR 1, IDE 1, extended id, RTR 0, r1 0, r0 0, DLC
    return (base << 27) | (0b11 << 25) | (ext << 7) | dlc, 39


def _crc_bits(crc: int, value: int, nbits: int) -> int:
    for i in range(nbits - 1, -1, -1):
        top = ((crc >> 14) ^ (value >> i)) & 1
        crc = (crc << 1) & 0x7FFF
        if top:
            crc ^= CRC15_POLY
    return crc


_CRC_TABLE = tuple(_crc_bits(0, b, 8) for b in range(256))
_HEAD_CRC: dict[int, int] = {}       # the CRC state after a header, by (header, length)


def crc15(value: int, nbits: int, data: bytes = b"") -> int:
    """CRC-15/CAN of `nbits` bits of `value` (MSB first) followed by the bytes `data`."""
    crc = _crc_bits(0, value, nbits)
    table = _CRC_TABLE
    for byte in data:
        crc = ((crc << 8) & 0x7FFF) ^ table[((crc >> 7) ^ byte) & 0xFF]
    return crc


def can_stuffable(ident: int, data: bytes, id_bits: int = 11) -> tuple[int, int]:
    """The stuffable bits of a data frame, SOF to the last CRC bit: (integer, count)."""
    n = len(data)
    if n > CAN_DATA_MAX:
        raise ValueError(f"data = {n} bytes: a classical CAN frame carries at most 8")
    head, hbits = can_header(ident, id_bits, n)
    body = (head << 8 * n) | int.from_bytes(data, "big")
    crc = _HEAD_CRC.get(head + (hbits << 40))
    if crc is None:
        crc = _HEAD_CRC[head + (hbits << 40)] = crc15(head, hbits)
    table = _CRC_TABLE
    for byte in data:
        crc = ((crc << 8) & 0x7FFF) ^ table[((crc >> 7) ^ byte) & 0xFF]
    return (body << 15) | crc, hbits + 8 * n + 15


def bit_string(value: int, nbits: int) -> str:
    return format(value, f"0{nbits}b")


def stuff(bits: str) -> str:
    """The bit string as sent: a complement bit after every five equal bits (reference)."""
    out = []
    last, count = "", 0
    for b in bits:
        out.append(b)
        count = count + 1 if b == last else 1
        last = b
        if count == 5:
            last = "1" if b == "0" else "0"
            out.append(last)
            count = 1
    return "".join(out)


def _stuff_step(state: int, bit: int) -> tuple[int, int]:
    """One bit through the stuffer: state last * 4 + (run - 1), or 8 before the first bit."""
    if state == 8:
        return 0, bit * 4
    last, run = divmod(state, 4)
    if bit != last:
        return 0, bit * 4
    if run == 3:                       # the fifth equal bit: a stuff bit of the other value
        return 1, (1 - bit) * 4
    return 0, state + 1


def _stuff_tables() -> tuple[tuple[int, ...], tuple[int, ...]]:
    bit, byte = [], []
    for state in range(9):
        bit += [n * 16 + s for n, s in (_stuff_step(state, b) for b in (0, 1))]
        for value in range(256):
            s, n = state, 0
            for i in range(7, -1, -1):
                k, s = _stuff_step(s, (value >> i) & 1)
                n += k
            byte.append(n * 16 + s)
    return tuple(bit), tuple(byte)


_STUFF_BIT, _STUFF_BYTE = _stuff_tables()


def stuff_count(value: int, nbits: int) -> int:
    """How many stuff bits `stuff` inserts into these bits: a byte at a time through a table
    of the stuffer's state (the last bit and its run, the stuff bits counted in)."""
    lead = nbits % 8
    n, s = 0, 8
    for i in range(nbits - 1, nbits - 1 - lead, -1):
        x = _STUFF_BIT[2 * s + ((value >> i) & 1)]
        n += x >> 4
        s = x & 15
    rest = nbits - lead
    for byte in (value & ((1 << rest) - 1)).to_bytes(rest // 8, "big"):
        x = _STUFF_BYTE[256 * s + byte]
        n += x >> 4
        s = x & 15
    return n


def can_frame_bits(ident: int, data: bytes, id_bits: int = 11) -> int:
    """The exact length of a data frame with these bits, stuffing included, intermission too."""
    value, nbits = can_stuffable(ident, data, id_bits)
    return nbits + stuff_count(value, nbits) + CAN_TAIL


def can_frame_bits_unstuffed(n: int, id_bits: int = 11) -> int:
    return (47 if id_bits == 11 else 67) + 8 * n


def can_frame_bits_worst(n: int, id_bits: int = 11) -> int:
    g = 34 if id_bits == 11 else 54
    return g + 8 * n + CAN_TAIL + (g + 8 * n - 1) // 4


def chunks(size: int, most: int) -> list[int]:
    """A message of `size` bytes split into frames of at most `most` bytes (one frame if 0)."""
    if size <= most:
        return [size]
    full, rest = divmod(size, most)
    return [most] * full + ([rest] if rest else [])


# Ethernet (IEEE 802.3) on the wire: preamble + SFD 8, header 14, FCS 4, inter-frame gap 12;
# the payload is padded to 46 bytes, so a frame takes at least 84 bytes of wire time.
ETH_OVERHEAD = 38
ETH_MIN_PAYLOAD = 46
ETH_MIN_WIRE = ETH_OVERHEAD + ETH_MIN_PAYLOAD


def ethernet_wire_bytes(payload: int) -> int:
    """Wire time of one frame in bytes: 38 + max(payload, 46)."""
    return ETH_OVERHEAD + max(payload, ETH_MIN_PAYLOAD)
