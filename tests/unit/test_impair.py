"""Impairment decisions are pure functions of (seed, link, joint, seq) with the stated rates."""

from __future__ import annotations

import pytest

from etc_cosim.config import LinkImpairment
from etc_cosim.wire.impair import LinkModel

H = 1e-3


def test_two_models_with_one_seed_agree_whatever_the_order_of_questions():
    cfg = LinkImpairment(loss=0.1, burst_p=0.02, burst_r=0.3, jitter_ms=3, duplicate=0.1)
    a, b = LinkModel(7, "sample", cfg, H), LinkModel(7, "sample", cfg, H)
    forward = [(a.lost(1, s), a.copies(1, s), a.delay_ticks(1, s)) for s in range(500)]
    b.lost(1, 499)                                   # jump ahead first
    backward = [(b.lost(1, s), b.copies(1, s), b.delay_ticks(1, s)) for s in reversed(range(500))]
    assert forward == backward[::-1]


def test_seed_link_and_joint_each_give_their_own_stream():
    cfg = LinkImpairment(loss=0.5)
    base = [LinkModel(1, "sample", cfg, H).lost(0, s) for s in range(200)]
    for other in (LinkModel(2, "sample", cfg, H), LinkModel(1, "command", cfg, H)):
        assert [other.lost(0, s) for s in range(200)] != base
    assert [LinkModel(1, "sample", cfg, H).lost(1, s) for s in range(200)] != base


@pytest.mark.parametrize("loss", [0.05, 0.2, 0.5])
def test_bernoulli_loss_rate(loss):
    m = LinkModel(3, "sample", LinkImpairment(loss=loss), H)
    rate = sum(m.lost(0, s) for s in range(20_000)) / 20_000
    assert abs(rate - loss) < 4 * (loss * (1 - loss) / 20_000) ** 0.5 + 1e-3


def test_gilbert_elliott_loses_in_bursts_at_the_stationary_rate():
    p, r = 0.02, 0.25
    m = LinkModel(5, "command", LinkImpairment(burst_p=p, burst_r=r), H)
    lost = [m.lost(0, s) for s in range(50_000)]
    assert abs(sum(lost) / len(lost) - p / (p + r)) < 0.015
    runs, length = [], 0
    for x in lost:
        if x:
            length += 1
        elif length:
            runs.append(length)
            length = 0
    assert abs(sum(runs) / len(runs) - 1 / r) < 0.5      # mean burst length 1/r


def test_delay_is_whole_periods_within_delay_and_delay_plus_jitter():
    m = LinkModel(1, "sample", LinkImpairment(delay_ms=2.0, jitter_ms=3.0), H)
    ticks = {m.delay_ticks(0, s) for s in range(2000)}
    assert ticks <= {2, 3, 4, 5} and len(ticks) >= 3
    assert LinkModel(1, "sample", LinkImpairment(delay_ms=0.3), H).delay_ticks(0, 0) == 1
    assert LinkModel(1, "sample", LinkImpairment(), H).delay_ticks(0, 0) == 0


def test_duplicate_rate():
    m = LinkModel(9, "sample", LinkImpairment(duplicate=0.3), H)
    assert abs(sum(m.copies(0, s) == 2 for s in range(10_000)) / 10_000 - 0.3) < 0.02
