"""At-least-once delivery on a real run over Zenoh: the controller stopped (SIGSTOP) for over a
second in the middle of a lockstep run leaves the plant in silence. Every resend_s of silence the
plant publishes its unanswered event samples again (same k, same seq); once the controller runs
again it drops each repeat and replays the command it had cached for that sample, and the plant
drops each replay. Counted by number at both ends and on the wire (a subscriber of our own), and
none of it reaches a node: the trace is the memory run's bit for bit."""

from __future__ import annotations

import json
import signal
import subprocess
import time
from collections import Counter

import numpy as np
import pytest

from etc_cosim import config
from etc_cosim.shell.options import DEFAULTS
from etc_cosim.shell.reference import run_memory
from etc_cosim.wire.keys import Keys
from etc_cosim.wire.transport import NetConfig, open_session
from tests.helpers import _wait, assert_bitwise_equal, counters

pytestmark = pytest.mark.slow

RUN_ID, DURATION, STOPPED_S = "resend-replay", "3", 1.5


def test_a_silent_controller_gets_the_samples_again_and_replays_its_cached_commands(
        tmp_path, router, procs):
    memory = run_memory(config.load(None, [f"run.duration_s={DURATION}",
                                           f'run.run_id="{RUN_ID}"']))
    keys = Keys(RUN_ID, 2)
    wire: Counter[str] = Counter()

    def heard(sample) -> None:
        wire[str(sample.key_expr)] += 1

    with open_session(NetConfig("client", (), (router.endpoint,))) as s:
        subs = [s.declare_subscriber(f"{keys.root}/link/**", heard),
                s.declare_subscriber(keys.measurement, heard)]
        common = ("--run-id", RUN_ID, "--set", f"run.duration_s={DURATION}")
        procs.role("observer", router, *common)
        controller = procs.role("controller", router, *common)
        plant = procs.role("plant", router, *common, "--json", str(tmp_path / "r.json"),
                           "--trace", str(tmp_path / "r.npz"), "--quiet",
                           stderr=subprocess.PIPE, text=True)
        _wait(lambda: wire[keys.measurement] >= 300, 120, "300 samples")
        controller.send_signal(signal.SIGSTOP)
        stopped_at = wire[keys.measurement]
        time.sleep(STOPPED_S)
        controller.send_signal(signal.SIGCONT)
        _, err = plant.communicate(timeout=300)
        assert plant.returncode == 0, err
        rep = json.loads((tmp_path / "r.json").read_text())
        sample, command = rep["links"]["sample"], rep["links"]["command"]
        on_wire = {lk: sum(wire[k] for k in keys.keys_of(lk)) for lk in ("sample", "command")}
        want = {"sample": sample["sent_messages"] + sample["resent_messages"],
                "command": command["sent_messages"] + command["resent_messages"]}
        _wait(lambda: {lk: sum(wire[k] for k in keys.keys_of(lk)) for lk in want} == want, 10,
              f"on the wire {on_wire}, the ledgers {want}")
        for sub in subs:
            sub.undeclare()

    print(f"stopped at sample ~{stopped_at} for {STOPPED_S} s: sample re-sent "
          f"{sample['resent_messages']}, on the wire {want}")
    # the plant was waiting at most a few samples later: the silence lasted well over
    # 4 x resend_s, and every round re-sent at least the one sample it waited for
    assert wire[keys.measurement] >= stopped_at
    rounds = int((STOPPED_S - 0.5) / DEFAULTS.resend_s)
    resent = sample["resent_messages"]
    assert resent >= rounds
    assert sample["deduplicated_messages"] == resent     # the controller dropped every repeat
    assert command["resent_messages"] == resent          # and replayed its cached command
    assert command["deduplicated_messages"] == resent    # which the plant dropped
    for a, b in (("measurement", "estimate"),):           # a late estimate, the same way
        assert rep["links"][a]["resent_messages"] == rep["links"][a]["deduplicated_messages"] \
            == rep["links"][b]["resent_messages"] == rep["links"][b]["deduplicated_messages"]
    assert rep["faults"]["events"] == [], "a stopped controller within the lease is not lost"
    assert rep["plant"]["resends"] == 0                  # trigger.resend_after is off
    with np.load(tmp_path / "r.npz") as data:
        trace = {k: data[k] for k in data.files}
    assert_bitwise_equal(memory.trace, trace)
    assert counters(rep) == counters(memory.report)      # the re-sends are counted apart
