"""Frame lengths: CAN bits against the formulas and hand-worked frames, the CRC-15 against its
published check value and a second algorithm, stuffing on known patterns, fragmentation, and
Ethernet's bytes on the wire."""

from __future__ import annotations

import random

import pytest

from etc_cosim import network as net
from etc_cosim.network import frames as fr
from etc_cosim.network.model import Rate


@pytest.mark.parametrize("n", range(9))
def test_can_frame_lengths_follow_the_formulas(n):
    assert fr.can_frame_bits_unstuffed(n, 11) == 47 + 8 * n
    assert fr.can_frame_bits_worst(n, 11) == 55 + 10 * n
    assert fr.can_frame_bits_unstuffed(n, 29) == 67 + 8 * n
    assert fr.can_frame_bits_worst(n, 29) == 80 + 10 * n
    rng = random.Random(n)
    for id_bits in (11, 29):
        for _ in range(50):
            data = bytes(rng.randrange(256) for _ in range(n))
            bits = fr.can_frame_bits(rng.randrange(2**id_bits), data, id_bits)
            assert fr.can_frame_bits_unstuffed(n, id_bits) <= bits
            assert bits <= fr.can_frame_bits_worst(n, id_bits)


def test_an_8_byte_frame_at_1_mbit_takes_111_to_135_us():
    bus = net.build(net.CanParams(bit_rate=1e6), [net.Flow("a", "b", "x")])
    assert bus.worst_frame_ps(8) == 135 * 10**6
    assert Rate(1e6).ps(fr.can_frame_bits_unstuffed(8)) == 111 * 10**6
    assert net.build(net.CanParams(bit_rate=125e3), [net.Flow("a", "b", "x")]).tau_bit == 8 * 10**6


def _crc_by_division(bits: str) -> int:
    """The remainder of M(x) x^15 / G(x) by long division on integers: another algorithm."""
    m = int(bits, 2) << 15 if bits else 0
    g = (1 << 15) | fr.CRC15_POLY
    for shift in range(m.bit_length() - 16, -1, -1):
        if m >> (shift + 15) & 1:
            m ^= g << shift
    return m


def test_crc15_has_its_published_check_value_and_agrees_with_long_division():
    assert fr.crc15(0, 0, b"123456789") == 0x059E      # CRC-15/CAN's check value
    rng = random.Random(1)
    for _ in range(300):
        nbits = rng.randrange(0, 40)
        value = rng.getrandbits(nbits) if nbits else 0
        data = bytes(rng.randrange(256) for _ in range(rng.randrange(9)))
        stream = (fr.bit_string(value, nbits) if nbits else "") + "".join(
            f"{b:08b}" for b in data)
        assert fr.crc15(value, nbits, data) == _crc_by_division(stream)


@pytest.mark.parametrize(("bits", "sent"), [
    ("00000", "000001"),
    ("111110", "1111100"),
    ("0000011111", "00000" "1" "1111" "0" "1"),      # the stuff bit starts the next run
    ("000000000", "000001" "0000"),
    ("0101010101", "0101010101"),
    ("0000111100001111", "0000111100001111"),
    ("00000" "1111" "0000" "1111", "00000" "1" "1111" "0" "0000" "1" "1111" "0"),
])
def test_stuffing_on_known_patterns(bits, sent):
    assert fr.stuff(bits) == sent
    assert fr.stuff_count(int(bits, 2), len(bits)) == len(sent) - len(bits)


def test_the_worst_case_count_is_reached_by_the_worst_pattern():
    for length in range(5, 120):
        pattern = ("00000" + "".join(("1111", "0000")[i % 2] for i in range(40)))[:length]
        assert fr.stuff_count(int(pattern, 2), length) == (length - 1) // 4


def test_a_hand_worked_frame_all_dominant():
    # id 0, no data: SOF, 11 id, RTR, IDE, r0, DLC 0000 are 19 zeros; the CRC of zeros is 0:
    # 34 zeros, stuffed after the 5th, 10th, ... 30th: 6 stuff bits, 34 + 6 + 13 = 53 bits
    value, nbits = fr.can_stuffable(0, b"")
    assert (value, nbits) == (0, 34)
    assert fr.stuff(fr.bit_string(value, nbits)) == ("00000" "1") * 6 + "0000"
    assert fr.can_frame_bits(0, b"") == 53


def test_a_hand_worked_frame_with_a_crc():
    # id 0x0F0, one byte 0xFF: SOF 0, id 000 1111 0000, RTR IDE r0 000, DLC 0001, data
    # 1111 1111, CRC 0x70AC = 111 0000 1010 1100 (checked by long division below)
    value, nbits = fr.can_stuffable(0x0F0, b"\xff")
    bits = fr.bit_string(value, nbits)
    assert bits == "0" "00011110000" "000" "0001" "11111111" "111000010101100"
    assert _crc_by_division(bits[:-15]) == 0x70AC
    # ten zeros from the id's tail to the DLC: stuffed after 5 and 10, the second stuff bit (1)
    # starts the run of ones (DLC 1, data, CRC 111): 1 + 12 ones, stuffed after 5 and 10
    assert fr.stuff(bits) == ("0000" "1111" "00000" "[1]" "00000" "[1]" "1111" "[0]" "11111" "[0]"
                             "111" "000010101100").replace("[", "").replace("]", "")
    assert fr.can_frame_bits(0x0F0, b"\xff") == 42 + 4 + 13


def test_zeros_stuff_more_than_alternating_bits():
    zeros = fr.can_frame_bits(0x555, bytes(8))
    alternating = fr.can_frame_bits(0x555, b"\x55" * 8)
    assert zeros >= alternating + 12         # 64 zeros alone need 12 stuff bits
    assert alternating - fr.can_frame_bits_unstuffed(8) <= 3   # only the header and CRC


def test_the_fast_count_equals_the_reference_stuffer():
    rng = random.Random(2)
    for _ in range(2000):
        id_bits = rng.choice((11, 29))
        data = bytes(rng.choice((0, 255, rng.randrange(256))) for _ in range(rng.randrange(9)))
        value, nbits = fr.can_stuffable(rng.randrange(2**id_bits), data, id_bits)
        assert fr.stuff_count(value, nbits) == len(fr.stuff(fr.bit_string(value, nbits))) - nbits


def test_extended_frame_layout():
    # SRR and IDE recessive after the 11 base bits, then 18 extension bits, RTR r1 r0 dominant
    value, nbits = fr.can_header(0x1ABCDEF5, 29, 3)
    assert nbits == 39
    b = fr.bit_string(value, nbits)
    assert b[0] == "0" and b[1:12] == f"{0x1ABCDEF5 >> 18:011b}" and b[12:14] == "11"
    assert b[14:32] == f"{0x1ABCDEF5 & 0x3FFFF:018b}" and b[32:35] == "000" and b[35:] == "0011"


def test_fragmentation():
    assert fr.chunks(0, 8) == [0]
    assert fr.chunks(8, 8) == [8]
    assert fr.chunks(20, 8) == [8, 8, 4]
    assert fr.chunks(16, 8) == [8, 8]
    bus = net.build(net.CanParams(), [net.Flow("a", "b", "x")])
    assert bus.frame_bits(0, 20) == [135, 135, 95]
    exact = net.build(net.CanParams(stuffing="exact"), [net.Flow("a", "b", "x")])
    data = bytes(range(20))
    assert exact.frame_bits(0, data) == [fr.can_frame_bits(0, data[:8]),
                                         fr.can_frame_bits(0, data[8:16]),
                                         fr.can_frame_bits(0, data[16:])]


def test_ethernet_bytes_on_the_wire():
    assert fr.ethernet_wire_bytes(0) == 84
    assert fr.ethernet_wire_bytes(46) == 84
    assert fr.ethernet_wire_bytes(47) == 85
    assert fr.ethernet_wire_bytes(1500) == 1538
    eth = net.build(net.EthernetParams(), [net.Flow("a", "b", "x")])
    assert eth.wire_bytes(10) == [84]
    assert eth.wire_bytes(1501) == [1538, 84]
    udp = net.build(net.EthernetParams(header_bytes=28), [net.Flow("a", "b", "x")])
    assert udp.wire_bytes(18) == [84]
    assert udp.wire_bytes(19) == [85]
    assert udp.wire_bytes(1473) == [1538, 84]
