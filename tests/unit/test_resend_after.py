"""trigger.resend_after = N at its boundary, on the plant node driven by hand: a joint whose command
was lost at sample s is sampled again at s + N exactly (not at s + N - 1, not at s + N + 1), once
per wait, each joint on its own; a command that arrives ends the wait; 0 never re-samples.

The periodic trigger with a period longer than the run fires at k = 0 only, so every other
sample the plant sends is a re-sample."""

from __future__ import annotations

import pytest

from etc_cosim import config
from etc_cosim.protocol import COMMAND, ESTIMATE, SAMPLE, Command, Estimate
from etc_cosim.shell import wiring

K = 12


def _drive(resend_after: int, lose: dict[int, set[int]]) -> tuple[list[list[int]], int]:
    """Run K samples in lockstep, answering every sample but losing the commands of the joints
    lose[k] at sample k; the joints sampled at each k, and the plant's re-sample count."""
    sc = config.load(None, ["trigger.kind=periodic", "trigger.periodic.period_samples=1000",
                            f"trigger.resend_after={resend_after}", "run.duration_s=0.05"])
    plant = wiring.plant(sc)
    outs, sampled = plant.start(), []
    for k in range(K):
        assert plant.k == k
        samples = [m for link, _, m in outs if link == SAMPLE]
        sampled.append([m.joint for m in samples])
        assert all(m.k == k and m.etm_p and m.etm_nu for m in samples)   # a forced sample
        outs = plant.handle(ESTIMATE, Estimate(k, (0.0, 0.0)))
        for m in samples:
            cmd = Command(k, m.seq, m.joint, 0.0, 0.0)
            lost = m.joint in lose.get(k, set())
            outs += plant.lost(COMMAND, cmd) if lost else plant.handle(COMMAND, cmd)
    return sampled, plant.resends


def test_a_lost_command_is_sampled_again_exactly_resend_after_samples_later():
    sampled, resends = _drive(3, {0: {0}})
    #            k = 0       1   2   3    4 ...
    assert sampled == [[0, 1], [], [], [0]] + [[]] * (K - 4)
    assert resends == 1


@pytest.mark.parametrize("n", [1, 2, 5])
def test_the_re_sample_comes_at_s_plus_n_for_every_n(n):
    sampled, resends = _drive(n, {0: {1}})
    assert [k for k, js in enumerate(sampled) if 1 in js] == [0, n]
    assert [k for k, js in enumerate(sampled) if 0 in js] == [0]       # its command came
    assert resends == 1


def test_each_lost_re_sample_restarts_the_wait_and_each_joint_waits_on_its_own():
    # joint 0 loses k = 0 and its re-sample at 3; joint 1 loses k = 0 and its re-sample at 3 is
    # served: 0 is sampled at 0, 3, 6; 1 at 0, 3
    sampled, resends = _drive(3, {0: {0, 1}, 3: {0}})
    assert sampled == [[0, 1], [], [], [0, 1], [], [], [0]] + [[]] * (K - 7)
    assert resends == 3


def test_a_command_that_arrives_ends_the_wait_and_zero_is_off():
    assert _drive(3, {}) == ([[0, 1]] + [[]] * (K - 1), 0)
    assert _drive(0, {0: {0, 1}}) == ([[0, 1]] + [[]] * (K - 1), 0)
