"""Monte Carlo draws by number, whatever the global random state: run i draws from its own
generator, numpy's default_rng([seed, i]), in the order the draws are given, for every
distribution; numpy's and the standard library's global states play no part."""

from __future__ import annotations

import random

import numpy as np
import pytest

from etc_cosim.shell import montecarlo

SEED, RUNS = 7, 4
KINDS = ("paper", "relative", "deadband")

# each distribution on a setting it can vary, and how run i's generator draws it
DRAWS = {
    "uniform": ("initial.q[0]=uniform(-0.5, 0.5)", "initial.q[0]",
                lambda g: float(g.uniform(-0.5, 0.5)), lambda s: s["initial"]["q"][0]),
    "normal": ("initial.qd[1]=normal(0.0, 0.2)", "initial.qd[1]",
               lambda g: float(g.normal(0.0, 0.2)), lambda s: s["initial"]["qd"][1]),
    "integers": ("run.substeps=integers(1, 50)", "run.substeps",
                 lambda g: int(g.integers(1, 50)), lambda s: s["run"]["substeps"]),
    "choice": ('trigger.kind=choice("paper", "relative", "deadband")', "trigger.kind",
               lambda g: KINDS[int(g.integers(3))], lambda s: s["trigger"]["kind"]),
}


def _scramble(state: int) -> None:
    """Put both global generators in a state of their own, and use them a little."""
    np.random.seed(state)
    random.seed(state)
    np.random.uniform(size=state % 5 + 1)
    random.random()


def _drawn(texts: list[str], runs: int = RUNS) -> list[tuple[dict, str]]:
    draws = [montecarlo.parse_draw(t) for t in texts]
    return [(c.params, c.key) for c in montecarlo.cells(None, ["run.duration_s=0.01"], draws,
                                                          runs, SEED, "memory")]


@pytest.mark.parametrize("name", list(DRAWS))
def test_each_distribution_draws_from_run_is_own_generator_whatever_the_global_state(name):
    text, key, by_hand, in_settings = DRAWS[name]
    want = [by_hand(np.random.default_rng([SEED, i])) for i in range(RUNS)]
    assert len(set(want)) > 1, "the runs draw different values"
    seen = []
    for state in (1, 2, 12345):
        _scramble(state)
        draws = [montecarlo.parse_draw(text)]
        cells = montecarlo.cells(None, ["run.duration_s=0.01"], draws, RUNS, SEED, "memory")
        assert [c.params for c in cells] == [{"run": i, key: want[i]} for i in range(RUNS)]
        assert [in_settings(c.settings) for c in cells] == want   # the run runs what it shows
        seen.append([c.key for c in cells])
    assert seen[0] == seen[1] == seen[2]


def test_several_draws_are_taken_in_the_order_given_from_one_generator_per_run():
    order = ("choice", "uniform", "integers", "normal")     # not the keys' sorted order
    texts = [DRAWS[name][0] for name in order]
    want = []
    for i in range(RUNS):
        g = np.random.default_rng([SEED, i])
        want.append({"run": i, **{DRAWS[name][1]: DRAWS[name][2](g) for name in order}})
    _scramble(3)
    first = _drawn(texts)
    _scramble(4)
    assert _drawn(texts) == first
    assert [p for p, _ in first] == want


def test_more_runs_leave_the_earlier_ones_as_they_were():
    texts = [DRAWS[name][0] for name in DRAWS]
    _scramble(5)
    few = _drawn(texts, 2)
    _scramble(6)
    assert _drawn(texts, 4)[:2] == few
