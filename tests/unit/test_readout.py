"""The sensors' readout: encoder quantisation and Gaussian noise, keyed by (seed, sample, joint)."""

from __future__ import annotations

import random

import numpy as np
import pytest

from etc_cosim.plant.sensor import Readout

Z2 = (0.0, 0.0)


def _noisy(seed: int = 0, q: float = 1e-3, qd: float = 1e-2, qdd: float = 0.1) -> Readout:
    return Readout(seed, Z2, (q, q), (qd, qd), (qdd, qdd))


def test_exact_settings_read_the_true_state_itself():
    r = Readout(0, Z2, Z2, Z2, Z2)
    x = (0.1, -0.2)
    assert r.read(5, x, x, x) == (x, x, x)


def test_a_draw_is_a_function_of_seed_sample_and_joint_never_of_global_random_state():
    a, b = _noisy(), _noisy()
    q, qd, qdd = (0.1, 0.2), (0.3, 0.4), (0.5, 0.6)
    random.seed(1)
    np.random.seed(1)
    first = a.read(7, q, qd, qdd)
    random.seed(2)
    np.random.seed(2)
    random.random()
    np.random.random(100)
    assert b.read(7, q, qd, qdd) == first == a.read(7, q, qd, qdd)   # asked again: the same
    assert a.read(8, q, qd, qdd) != first                             # another sample
    assert _noisy(seed=1).read(7, q, qd, qdd) != first                # another seed
    # another joint's setting does not move this joint's draw
    lone = Readout(0, Z2, (1e-3, 0.0), (1e-2, 0.0), (0.1, 0.0)).read(7, q, qd, qdd)
    assert [m[0] for m in lone] == [m[0] for m in first]
    assert [m[1] for m in lone] == [q[1], qd[1], qdd[1]]


def test_the_noise_has_the_standard_deviation_set_and_no_bias():
    r = _noisy(q=2e-3)
    n = 20_000
    draws = np.array([r.read(k, Z2, Z2, Z2)[0][0] for k in range(n)])
    assert abs(draws.mean()) < 4 * 2e-3 / np.sqrt(n)
    assert draws.std() == pytest.approx(2e-3, rel=0.03)
    # the two joints and the three quantities draw independently
    both = np.array([[m[0][0], m[0][1], m[1][0] / 5] for k in range(2000)
                     for m in [_noisy(q=2e-3, qd=1e-2).read(k, Z2, Z2, Z2)]])
    corr = np.corrcoef(both.T)
    assert np.abs(corr[np.triu_indices(3, 1)]).max() < 0.1


def test_the_encoder_counts_whole_steps_of_the_noisy_angle():
    step = 1e-3
    r = Readout(0, (step, step), Z2, Z2, Z2)
    q = (0.12345, -0.0004999)
    (q_m, _, _) = r.read(0, q, Z2, Z2)
    assert q_m == (0.123, -0.0)
    counts = [x / step for x in r.read(3, (0.5004, 0.7), Z2, Z2)[0]]
    assert counts == [round(c) for c in counts]
    noisy = Readout(0, (step, step), (1e-3, 1e-3), Z2, Z2)
    for k in range(50):
        q_m = noisy.read(k, (0.3, 0.3), Z2, Z2)[0]
        assert all(abs(x / step - round(x / step)) < 1e-9 for x in q_m)
