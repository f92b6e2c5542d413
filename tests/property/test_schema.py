"""The wire schema: exact round trips, and strict rejection of everything else with a reason."""

from __future__ import annotations

import math
import struct
from typing import Any

import msgpack
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from etc_cosim.protocol import (
    COMMAND,
    ESTIMATE,
    LINKS,
    MEASUREMENT,
    SAMPLE,
    Command,
    Estimate,
    Measurement,
    Sample,
)
from etc_cosim.wire import schema
from etc_cosim.wire.schema import MAX_ABS, Codec, SchemaError, run_tag

REASONS = {"oversize", "malformed", "version", "kind", "run", "fields", "type", "non_finite",
           "range", "joint", "joint_count"}
LINK_OF = {Measurement: MEASUREMENT, Estimate: ESTIMATE, Sample: SAMPLE, Command: COMMAND}
RUN = "run-a"
N = 2

FAST = settings(max_examples=150, deadline=None,
                suppress_health_check=[HealthCheck.too_slow])

# -- strategies ----------------------------------------------------------------------------

EDGE_FLOATS = [0.0, -0.0, 5e-324, -5e-324, 2.2250738585072009e-308, 2.2250738585072014e-308,
               1e-310, -1e-310, MAX_ABS, -MAX_ABS, 1.0, -1.0, 0.1, math.pi]
finite = st.one_of(st.sampled_from(EDGE_FLOATS),
                   st.floats(min_value=-MAX_ABS, max_value=MAX_ABS),
                   st.floats(allow_nan=False, allow_infinity=False, allow_subnormal=True,
                             min_value=-1e-300, max_value=1e-300))
index = st.integers(min_value=0, max_value=2**64 - 1)
small_index = st.integers(min_value=0, max_value=2**31)


def vec(n: int) -> st.SearchStrategy[tuple[float, ...]]:
    return st.tuples(*[finite] * n)


def messages(n: int) -> st.SearchStrategy[Any]:
    joint = st.integers(min_value=0, max_value=n - 1)
    meas = st.builds(Measurement, index, finite, vec(n), vec(n), vec(n), vec(n))
    est = st.builds(Estimate, index, vec(n))
    smp = st.builds(Sample, index, index, joint, finite, finite, finite, st.booleans(),
                    st.booleans())
    opt = st.one_of(st.none(), finite)
    cmd = st.builds(Command, index, index, joint, opt, opt).filter(
        lambda c: c.phi_p is not None or c.u_nu is not None)
    return st.one_of(meas, est, smp, cmd)


@st.composite
def codec_and_message(draw):
    n = draw(st.integers(min_value=1, max_value=6))
    return Codec(RUN, n), draw(messages(n))


def canon(x: Any) -> Any:
    """A comparable form that keeps exact types and float bits (-0.0 != 0.0, subnormals)."""
    if type(x) is float:
        return ("f", struct.pack("<d", x))
    if type(x) in (tuple, list) or isinstance(x, tuple):
        return (type(x).__name__, tuple(canon(v) for v in x))
    return (type(x).__name__, x)


def joint_of(msg: Any) -> int | None:
    return msg.joint if type(msg) in (Sample, Command) else None


# -- round trips ---------------------------------------------------------------------------


@FAST
@given(codec_and_message())
def test_every_message_round_trips_bit_for_bit(cm):
    codec, msg = cm
    link = LINK_OF[type(msg)]
    payload = codec.encode(msg)
    assert len(payload) <= codec.max_bytes
    for key_joint in {None, joint_of(msg)}:
        out = codec.decode(link, payload, key_joint)
        assert type(out) is type(msg)
        assert canon(out) == canon(msg)
        assert codec.encode(out) == payload


@pytest.mark.parametrize("x", EDGE_FLOATS)
def test_edge_floats_keep_their_bits(x):
    codec = Codec(RUN, 1)
    msg = Measurement(3, x, (x,), (-x,), (x,), (x,))
    out = codec.decode(MEASUREMENT, codec.encode(msg))
    assert struct.pack("<d", out.t) == struct.pack("<d", x)
    assert out.qd[0].hex() == (-x).hex()
    assert math.copysign(1.0, out.q[0]) == math.copysign(1.0, x)


def test_command_with_only_one_loop_round_trips():
    codec = Codec(RUN, N)
    for msg in (Command(1, 2, 1, -0.0, None), Command(1, 2, 0, None, 5e-324)):
        out = codec.decode(COMMAND, codec.encode(msg), msg.joint)
        assert canon(out) == canon(msg)


# -- garbage -------------------------------------------------------------------------------

packable_int = st.integers(min_value=-(2**63), max_value=2**64 - 1)
msgpack_values = st.recursive(
    st.none() | st.booleans() | packable_int
    | st.floats() | st.text(max_size=8) | st.binary(max_size=8),
    lambda kids: st.lists(kids, max_size=4)
    | st.dictionaries(st.text(max_size=6), kids, max_size=4),
    max_leaves=12)


def _check_rejection(codec: Codec, link: str, payload: bytes, joint: int | None) -> None:
    try:
        codec.decode(link, payload, joint)
    except SchemaError as exc:
        assert exc.reason in REASONS, exc.reason
        assert isinstance(exc, ValueError)
    # a lucky valid message is fine; any other exception escapes and fails the test


@FAST
@given(st.integers(min_value=1, max_value=6), st.sampled_from(LINKS),
       st.binary(max_size=700), st.one_of(st.none(), st.integers(0, 5)))
def test_random_bytes_only_ever_raise_schema_errors(n, link, payload, joint):
    _check_rejection(Codec(RUN, n), link, payload, joint)


@FAST
@given(st.sampled_from(LINKS), msgpack_values)
def test_random_msgpack_objects_only_ever_raise_schema_errors(link, obj):
    _check_rejection(Codec(RUN, N), link, msgpack.packb(obj, use_bin_type=True), None)


@FAST
@given(st.sampled_from(LINKS), st.data())
def test_near_valid_maps_only_ever_raise_schema_errors(link, data):
    """A correct header with a random choice of the link's fields holding random values."""
    codec = Codec(RUN, N)
    names = sorted(schema._FIELDS[link] - {"v", "kind", "run"})
    chosen = data.draw(st.lists(st.sampled_from(names), unique=True))
    d: dict[str, Any] = {"v": 1, "kind": schema.KIND[link], "run": codec.run}
    for name in chosen:
        d[name] = data.draw(msgpack_values | st.lists(finite | packable_int, max_size=3))
    joint = data.draw(st.one_of(st.none(), st.integers(0, 3)))
    _check_rejection(codec, link, msgpack.packb(d, use_bin_type=True), joint)


# -- structurally wrong messages -----------------------------------------------------------

VALID = {
    MEASUREMENT: Measurement(7, 0.007, (0.1, -0.2), (1.0, 2.0), (3.0, -4.0), (0.5, 0.25)),
    ESTIMATE: Estimate(7, (0.01, -0.02)),
    SAMPLE: Sample(7, 3, 1, 0.007, 0.1, -0.2, True, False),
    COMMAND: Command(7, 3, 1, 0.5, -0.25),
}
KEY_JOINT = {MEASUREMENT: None, ESTIMATE: None, SAMPLE: 1, COMMAND: 1}
VECTORS = {MEASUREMENT: ["q", "qd", "qdd", "tau"], ESTIMATE: ["w_hat"], SAMPLE: [],
           COMMAND: []}
FLOATS = {MEASUREMENT: ["t"], ESTIMATE: [], SAMPLE: ["t", "q", "qd"],
          COMMAND: ["phi_p", "u_nu"]}
INTS = {MEASUREMENT: ["k"], ESTIMATE: ["k"], SAMPLE: ["k", "seq", "j"],
        COMMAND: ["k", "seq", "j"]}
BOOLS = {SAMPLE: ["p", "nu"]}


def valid_map(link: str) -> dict[str, Any]:
    return msgpack.unpackb(Codec(RUN, N).encode(VALID[link]), raw=False)


def reject(link: str, d: Any, joint: int | str | None = "key", codec: Codec | None = None):
    payload = msgpack.packb(d, use_bin_type=True)
    codec = codec or Codec(RUN, N)
    with pytest.raises(SchemaError) as info:
        codec.decode(link, payload, KEY_JOINT[link] if joint == "key" else joint)
    return info.value.reason


def test_the_baseline_maps_are_valid():
    codec = Codec(RUN, N)
    for link, msg in VALID.items():
        payload = msgpack.packb(valid_map(link), use_bin_type=True)
        assert codec.decode(link, payload, KEY_JOINT[link]) == msg


def _drop_cases():
    header = {"v": "version", "kind": "kind", "run": "run"}
    for link in LINKS:
        for key in sorted(schema._FIELDS[link]):
            if link == COMMAND and key in ("phi_p", "u_nu"):
                continue  # optional: dropping one of them leaves a valid command
            yield link, key, header.get(key, "fields")


@pytest.mark.parametrize(("link", "key", "reason"), list(_drop_cases()))
def test_dropping_a_key_is_rejected(link, key, reason):
    d = valid_map(link)
    del d[key]
    assert reject(link, d) == reason


@pytest.mark.parametrize("link", LINKS)
@pytest.mark.parametrize("extra", ["x", "K", "joint", "w_hat2", ""])
def test_an_unknown_key_is_rejected(link, extra):
    d = valid_map(link)
    assert extra not in d
    d[extra] = 0.0
    assert reject(link, d) == "fields"


def test_a_bytes_key_is_an_unknown_key():
    d = valid_map(ESTIMATE)
    del d["k"]
    d[b"k"] = 7
    assert reject(ESTIMATE, d) == "fields"


def test_a_command_with_neither_phi_p_nor_u_nu_is_rejected():
    d = valid_map(COMMAND)
    del d["phi_p"], d["u_nu"]
    assert reject(COMMAND, d) == "fields"


NOT_FLOAT = [1, 0, True, False, "0.5", b"0.5", None, [0.5], {"x": 0.5}]
NOT_INT = [1.0, 0.0, True, False, "1", None, [1], {"k": 1}]
NOT_BOOL = [1, 0, 1.0, "true", None, [True]]


def _type_cases():
    for link in LINKS:
        for name in FLOATS[link]:
            for bad in NOT_FLOAT:
                yield link, name, bad
        for name in INTS[link]:
            for bad in NOT_INT:
                yield link, name, bad
        for name in BOOLS.get(link, []):
            for bad in NOT_BOOL:
                yield link, name, bad


@pytest.mark.parametrize(("link", "name", "bad"), list(_type_cases()))
def test_a_scalar_of_the_wrong_type_is_rejected(link, name, bad):
    d = valid_map(link)
    d[name] = bad
    assert reject(link, d) == "type"


def _element_cases():
    for link in (MEASUREMENT, ESTIMATE):
        for name in VECTORS[link]:
            for bad in [1, True, "0.1", None, [0.1], {"a": 1.0}, b"\x00"]:
                for pos in range(N):
                    yield link, name, pos, bad


@pytest.mark.parametrize(("link", "name", "pos", "bad"), list(_element_cases()))
def test_a_vector_entry_of_the_wrong_type_is_rejected(link, name, pos, bad):
    d = valid_map(link)
    d[name][pos] = bad
    assert reject(link, d) == "type"


@pytest.mark.parametrize("link", [MEASUREMENT, ESTIMATE])
@pytest.mark.parametrize("length", [0, 1, 3, 7])
def test_a_vector_of_the_wrong_length_is_rejected(link, length):
    for name in VECTORS[link]:
        d = valid_map(link)
        d[name] = [0.5] * length
        assert reject(link, d) == "joint_count", name


@pytest.mark.parametrize("link", [MEASUREMENT, ESTIMATE])
@pytest.mark.parametrize("bad", [0.5, 1, None, "ab", {"a": 1.0, "b": 2.0}])
def test_a_vector_field_holding_no_array_is_rejected(link, bad):
    # a scalar or map where an array belongs: either reason describes it
    for name in VECTORS[link]:
        d = valid_map(link)
        d[name] = bad
        assert reject(link, d) in {"joint_count", "type"}, name


def test_a_payload_for_another_joint_count_is_rejected():
    payload = Codec(RUN, 2).encode(VALID[MEASUREMENT])
    for n in (1, 3):
        with pytest.raises(SchemaError) as info:
            Codec(RUN, n).decode(MEASUREMENT, payload)
        assert info.value.reason == "joint_count"


NON_FINITE = [math.nan, math.inf, -math.inf, -math.nan]


def _non_finite_cases():
    for link in LINKS:
        for name in FLOATS[link]:
            for bad in NON_FINITE:
                yield link, name, None, bad
        for name in VECTORS[link]:
            for pos in range(N):
                for bad in NON_FINITE:
                    yield link, name, pos, bad


@pytest.mark.parametrize(("link", "name", "pos", "bad"), list(_non_finite_cases()))
def test_non_finite_floats_are_rejected(link, name, pos, bad):
    d = valid_map(link)
    if pos is None:
        d[name] = bad
    else:
        d[name][pos] = bad
    assert reject(link, d) == "non_finite"


@pytest.mark.parametrize("link", LINKS)
@pytest.mark.parametrize("v", [0, 2, -1, 255, 2**32, "1", b"\x01", None, [1], 1.5])
def test_a_wrong_version_is_rejected(link, v):
    d = valid_map(link)
    d["v"] = v
    assert reject(link, d) == "version"


@pytest.mark.parametrize("v", [True, 1.0])
def test_a_version_that_only_compares_equal_to_1_is_rejected(v):
    # the docstring promises "anything but exactly the expected map" is refused
    d = valid_map(MEASUREMENT)
    d["v"] = v
    assert reject(MEASUREMENT, d) == "version"


@pytest.mark.parametrize("link", LINKS)
def test_a_wrong_kind_is_rejected(link):
    for kind in [*(k for k in schema.KIND.values() if k != schema.KIND[link]),
                 schema.KIND[link].upper(), schema.KIND[link].encode(), link, "", None, 1]:
        d = valid_map(link)
        d["kind"] = kind
        assert reject(link, d) == "kind", kind


@pytest.mark.parametrize(("encoded_as", "decoded_as"),
                         [(a, b) for a in LINKS for b in LINKS if a != b])
def test_a_message_on_the_wrong_link_is_rejected(encoded_as, decoded_as):
    payload = Codec(RUN, N).encode(VALID[encoded_as])
    with pytest.raises(SchemaError) as info:
        Codec(RUN, N).decode(decoded_as, payload, KEY_JOINT[decoded_as])
    assert info.value.reason == "kind"


@pytest.mark.parametrize("link", LINKS)
def test_a_wrong_run_tag_is_rejected(link):
    tag = run_tag(RUN)
    for bad in [tag + 1, tag ^ 1, 0, run_tag("run-b"), -1, str(tag), None, [tag]]:
        d = valid_map(link)
        d["run"] = bad
        assert reject(link, d) == "run", bad


def test_a_run_tag_that_only_compares_equal_is_rejected():
    d = valid_map(SAMPLE)
    d["run"] = float(d["run"])
    assert reject(SAMPLE, d) == "run"


@FAST
@given(codec_and_message(), st.text(alphabet="abcdefghijklmnopqrstuvwxyz0123456789-_",
                                    min_size=1, max_size=12))
def test_a_payload_of_another_run_is_rejected(cm, other):
    codec, msg = cm
    assume(run_tag(other) != codec.run)
    payload = Codec(other, codec.n).encode(msg)
    with pytest.raises(SchemaError) as info:
        codec.decode(LINK_OF[type(msg)], payload, joint_of(msg))
    assert info.value.reason == "run"


@pytest.mark.parametrize("link", [SAMPLE, COMMAND])
@pytest.mark.parametrize("j", [N, N + 1, 2**32, 2**64 - 1])
def test_a_joint_index_out_of_range_is_rejected(link, j):
    d = valid_map(link)
    d["j"] = j
    assert reject(link, d, joint=None) == "joint"


@pytest.mark.parametrize("link", [SAMPLE, COMMAND])
def test_a_joint_not_matching_the_key_is_rejected(link):
    d = valid_map(link)
    assert d["j"] == 1
    assert reject(link, d, joint=0) == "joint"
    d["j"] = 0
    assert reject(link, d, joint=1) == "joint"
    codec = Codec(RUN, N)
    assert codec.decode(link, msgpack.packb(d), 0).joint == 0


@pytest.mark.parametrize(("link", "name"),
                         [(lk, nm) for lk in LINKS for nm in INTS[lk]])
@pytest.mark.parametrize("neg", [-1, -2, -(2**31), -(2**63)])
def test_negative_indices_are_rejected(link, name, neg):
    d = valid_map(link)
    d[name] = neg
    assert reject(link, d, joint=None) == "type"


@pytest.mark.parametrize("obj", [[1, "meas"], 1, 1.0, "meas", b"meas", None, True, []])
def test_a_payload_that_is_not_a_map_is_malformed(obj):
    assert reject(MEASUREMENT, obj) == "malformed"


def test_a_map_with_non_string_keys_is_malformed():
    d = valid_map(MEASUREMENT)
    d[1] = 2.0
    assert reject(MEASUREMENT, d) == "malformed"


# -- oversize and trailing bytes ------------------------------------------------------------


def _padded(codec: Codec, link: str, size: int) -> bytes:
    """A valid map of `link` plus an unknown string field, packed to exactly `size` bytes."""
    for pad in range(size):
        d = msgpack.unpackb(codec.encode(VALID[link]), raw=False)
        d["pad"] = "x" * pad
        payload = msgpack.packb(d, use_bin_type=True)
        if len(payload) == size:
            return payload
    raise AssertionError(f"cannot pad to {size} bytes")


@pytest.mark.parametrize("n", [1, 2, 3, 6, 12, 24, 48])
def test_the_largest_message_of_every_link_is_within_max_bytes(n):
    """Every field at its widest in msgpack: indices of 2**64 - 1 and float64 values."""
    codec, big, x = Codec(RUN, n), 2**64 - 1, -math.pi
    v = (x,) * n
    for msg in (Measurement(big, x, v, v, v, v), Estimate(big, v),
                Sample(big, big, n - 1, x, x, x, True, True), Command(big, big, n - 1, x, x)):
        payload = codec.encode(msg)
        assert len(payload) <= codec.max_bytes, (type(msg).__name__, len(payload))
        assert canon(codec.decode(LINK_OF[type(msg)], payload, n - 1 if joint_of(msg) is not None
                                  else None)) == canon(msg)


@pytest.mark.parametrize("link", LINKS)
def test_oversize_starts_just_above_max_bytes(link):
    codec = Codec(RUN, N)
    with pytest.raises(SchemaError) as info:
        codec.decode(link, _padded(codec, link, codec.max_bytes), KEY_JOINT[link])
    assert info.value.reason == "fields"  # parsed: the pad is an unknown key
    with pytest.raises(SchemaError) as info:
        codec.decode(link, _padded(codec, link, codec.max_bytes + 1), KEY_JOINT[link])
    assert info.value.reason == "oversize"


@FAST
@given(st.integers(min_value=1, max_value=6), st.sampled_from(LINKS),
       st.integers(min_value=1, max_value=2000), st.binary(max_size=64))
def test_oversize_is_rejected_before_parsing(n, link, extra, head):
    codec = Codec(RUN, n)
    payload = (head + b"\x00" * (codec.max_bytes + extra))[: codec.max_bytes + extra]

    def boom(*args, **kwargs):
        raise AssertionError("oversize payload was parsed")

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(schema.msgpack, "unpackb", boom)
        with pytest.raises(SchemaError) as info:
            codec.decode(link, payload)
    assert info.value.reason == "oversize"


@FAST
@given(codec_and_message(), st.integers(min_value=1, max_value=1000))
def test_a_valid_message_padded_past_the_limit_is_oversize(cm, extra):
    codec, msg = cm
    payload = codec.encode(msg)
    payload += b"\xc0" * (codec.max_bytes - len(payload) + extra)
    with pytest.raises(SchemaError) as info:
        codec.decode(LINK_OF[type(msg)], payload, joint_of(msg))
    assert info.value.reason == "oversize"


@FAST
@given(codec_and_message(), st.binary(min_size=1, max_size=32))
def test_trailing_bytes_are_malformed(cm, tail):
    codec, msg = cm
    payload = codec.encode(msg) + tail
    assert len(payload) <= codec.max_bytes
    with pytest.raises(SchemaError) as info:
        codec.decode(LINK_OF[type(msg)], payload, joint_of(msg))
    assert info.value.reason == "malformed"


def test_schema_error_is_a_value_error_naming_reason_and_field():
    d = valid_map(MEASUREMENT)
    d["t"] = "soon"
    with pytest.raises(ValueError, match=r"^type: .*t = 'soon'"):
        Codec(RUN, N).decode(MEASUREMENT, msgpack.packb(d))


@pytest.mark.parametrize("value", [MAX_ABS * (1 + 1e-15), -1e300, 1.7976931348623157e308])
def test_floats_beyond_the_plausible_range_are_rejected_as_range(value):
    """Huge but finite numbers would overflow the laws' powers in the receiving node."""
    codec = Codec(RUN, N)
    for msg, link in [(Sample(1, 0, 0, 0.001, value, 0.0, True, False), SAMPLE),
                      (Estimate(1, (value, 0.0)), ESTIMATE)]:
        with pytest.raises(SchemaError) as err:
            codec.decode(link, codec.encode(msg), 0 if link == SAMPLE else None)
        assert err.value.reason == "range"
