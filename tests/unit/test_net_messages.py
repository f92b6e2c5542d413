"""The network's two messages (the plant's NetDone, the network's NetTick): round trip, and
every malformed one refused with its reason, as the other messages are."""

from __future__ import annotations

import msgpack
import pytest

from etc_cosim.protocol import NETDONE, NETTICK, NetDone, NetTick
from etc_cosim.wire.schema import Codec, SchemaError

CODEC = Codec("default", 2)


def _raw(link: str, **fields) -> bytes:
    d = {"v": 1, "kind": "done" if link == NETDONE else "tick", "run": CODEC.run, "k": 3}
    d.update({"into": 1, "stop": False} if link == NETDONE else {"expect": 2, "dropped": []})
    d.update(fields)
    return msgpack.packb({k: v for k, v in d.items() if v is not ...}, use_bin_type=True)


@pytest.mark.parametrize("msg", [NetDone(0, 0, False), NetDone(7, 2, True), NetTick(5, 0, ()),
                                 NetTick(9, 3, (("sample", 1, 4, "overflow"),
                                                ("command", 0, 2, "loss")))])
def test_a_net_message_decodes_to_itself(msg):
    link = NETDONE if type(msg) is NetDone else NETTICK
    assert CODEC.decode(link, CODEC.encode(msg)) == msg


@pytest.mark.parametrize(("link", "fields", "reason"), [
    (NETDONE, {"run": 12345}, "run"),
    (NETDONE, {"v": 2}, "version"),
    (NETDONE, {"kind": "tick"}, "kind"),
    (NETDONE, {"into": -1}, "type"),
    (NETDONE, {"stop": 1}, "type"),
    (NETDONE, {"into": ...}, "fields"),
    (NETDONE, {"extra": 1}, "fields"),
    (NETTICK, {"expect": 1.5}, "type"),
    (NETTICK, {"dropped": [["sample", 2, 0, "overflow"]]}, "type"),      # no joint 2
    (NETTICK, {"dropped": [["sample", 0, 0, "lost"]]}, "type"),          # no such reason
    (NETTICK, {"dropped": [["measurement", 0, 0, "loss"]]}, "type"),     # not a network link
    (NETTICK, {"dropped": "none"}, "type"),
    (NETTICK, {"k": -1}, "type"),
])
def test_a_malformed_net_message_is_refused_with_its_reason(link, fields, reason):
    with pytest.raises(SchemaError) as exc:
        CODEC.decode(link, _raw(link, **fields))
    assert exc.value.reason == reason
