"""The nominal arm models of eq. (1): M, C, G, J, tip and P, checked against the mechanics.

Every check here is a property the physics demands (symmetry and definiteness of M, skew-symmetry
of M' - 2C, G = dP/dq, J = d tip / dq) or an independent re-derivation (the closed form of
docs/equations.md typed again here, centre-of-mass Jacobians by finite differences).
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from etc_cosim import config
from etc_cosim.core.arm import LinkParams, TwoLinkArm, planar_points
from etc_cosim.shell import wiring

pa = pytest.importorskip("etc_cosim.core.pinocchio_arm")   # the robots extra

PAPER = config.load().arm
PAPER_PARAMS = LinkParams(m=PAPER.m, l=PAPER.l, r=PAPER.r, I=PAPER.I, g=PAPER.g)
TWO = TwoLinkArm(PAPER_PARAMS)
CHAIN2 = pa.planar_chain(PAPER_PARAMS)     # the same arm, a Pinocchio model built in code
PARAMS = {id(TWO): PAPER_PARAMS, id(CHAIN2): PAPER_PARAMS}

FAST = settings(max_examples=40, deadline=None)

angle = st.floats(-math.pi, math.pi, allow_nan=False)
rate = st.floats(-3.0, 3.0, allow_nan=False)


def states(n):
    return st.tuples(st.tuples(*[angle] * n), st.tuples(*[rate] * n))


@st.composite
def chain_params(draw, n):
    """Random positive link parameters, centre of mass inside the link."""
    pos = st.floats(0.1, 3.0)
    m = tuple(draw(pos) for _ in range(n))
    l = tuple(draw(st.floats(0.1, 1.0)) for _ in range(n))
    r = tuple(li * draw(st.floats(0.05, 1.0)) for li in l)
    I = tuple(draw(st.floats(1e-3, 0.5)) for _ in range(n))
    return LinkParams(m=m, l=l, r=r, I=I, g=draw(st.floats(0.0, 20.0)))


@st.composite
def chain_and_state(draw, sizes=(3, 4)):
    n = draw(st.sampled_from(sizes))
    q, qd = draw(states(n))
    p = draw(chain_params(n))
    model = pa.planar_chain(p)
    PARAMS[id(model)] = p
    return model, q, qd


def params(model):
    return PARAMS[id(model)]


def paper_model_and_state():
    return st.tuples(st.sampled_from([TWO, CHAIN2]), *[st.tuples(*[s] * 2) for s in (angle, rate)])


def arr(a):
    return np.asarray(a, dtype=float)


def mass_rate_fd(model, q, qd, s=1e-6):
    """M' = dM/dt along qd: central difference of M(q + s qd)."""
    qp = tuple(a + s * b for a, b in zip(q, qd, strict=True))
    qm = tuple(a - s * b for a, b in zip(q, qd, strict=True))
    return (arr(model.terms(qp, qd)[0]) - arr(model.terms(qm, qd)[0])) / (2 * s)


def grad_fd(f, q, s=1e-6):
    out = []
    for i in range(len(q)):
        qp, qm = list(q), list(q)
        qp[i] += s
        qm[i] -= s
        out.append((np.asarray(f(tuple(qp))) - np.asarray(f(tuple(qm)))) / (2 * s))
    return np.array(out)  # row i: d f / d q_i


# --- M(q) -----------------------------------------------------------------------------------

def check_spd(M):
    M = arr(M)
    assert np.allclose(M, M.T, rtol=1e-13, atol=1e-15), M
    eig = np.linalg.eigvalsh(M)
    assert eig.min() > 0.0, eig
    np.linalg.cholesky(M)  # raises if not positive definite


@FAST
@given(paper_model_and_state())
def test_mass_matrix_is_symmetric_positive_definite_for_the_paper_arm(case):
    model, q, qd = case
    check_spd(model.terms(q, qd)[0])


@FAST
@given(chain_and_state())
def test_mass_matrix_is_symmetric_positive_definite_for_3_and_4_link_chains(case):
    model, q, qd = case
    check_spd(model.terms(q, qd)[0])


def com_positions(p, q):
    """Centre of mass of every link, derived here independently of etc_cosim.core.arm."""
    x = y = th = 0.0
    out = []
    for li, ri, qi in zip(p.l, p.r, q, strict=True):
        th += qi
        out.append((x + ri * math.cos(th), y + ri * math.sin(th)))
        x += li * math.cos(th)
        y += li * math.sin(th)
    return np.array(out)


@FAST
@given(chain_and_state(sizes=(2, 3, 4)))
def test_chain_mass_matrix_equals_sum_of_link_jacobian_grams(case):
    """M = sum_i m_i Jv_i^T Jv_i + I_i a_i a_i^T, Jv_i by finite differences of the COM."""
    model, q, qd = case
    p, n = params(model), model.n
    dcom = grad_fd(lambda qq: com_positions(p, qq), q)  # (n_q, links, 2)
    M_ref = np.zeros((n, n))
    for i in range(n):
        Jv = dcom[:, i, :].T                 # 2 x n
        a = (np.arange(n) <= i).astype(float)  # link i turns with joints 0..i
        M_ref += p.m[i] * Jv.T @ Jv + p.I[i] * np.outer(a, a)
    # floor: rounding of the COM differences, ~4e-10 sum(m) sum(l)^2 at step 1e-6
    floor = 1e-8 * sum(p.m) * sum(p.l) ** 2
    assert np.allclose(arr(model.terms(q, qd)[0]), M_ref, rtol=1e-7, atol=floor)


def test_two_link_mass_matrix_matches_hand_values_at_q2_zero():
    """At q2 = 0: M11 = m1 r1^2 + m2 (l1 + r2)^2 + I1 + I2, M12 = m2 (r2^2 + l1 r2) + I2."""
    m1, m2 = PAPER.m
    l1, _ = PAPER.l
    r1, r2 = PAPER.r
    I1, I2 = PAPER.I
    M = TWO.terms((0.3, 0.0), (0.0, 0.0))[0]
    assert M[0][0] == pytest.approx(m1 * r1**2 + m2 * (l1 + r2) ** 2 + I1 + I2, rel=1e-14)
    assert M[0][1] == pytest.approx(m2 * (r2**2 + l1 * r2) + I2, rel=1e-14)
    assert M[1][1] == pytest.approx(m2 * r2**2 + I2, rel=1e-14)


# --- C(q, qd): M' - 2C skew, C qd consistent ---------------------------------------------------

def check_skew(model, q, qd, x):
    Mdot = mass_rate_fd(model, q, qd)
    C = arr(model.coriolis(q, qd))
    S = Mdot - 2.0 * C
    scale = max(np.abs(Mdot).max(), np.abs(2.0 * C).max())
    # finite-difference floor: rounding of M(q +- s qd) gives ~eps |M| / s = 2e-10 |M| at s = 1e-6
    floor = 1e-8 * np.abs(arr(model.terms(q, qd)[0])).max()
    tol = 1e-6 * scale + floor
    assert np.abs(S + S.T).max() <= tol, (S, scale)
    xv = arr(x)
    assert abs(xv @ S @ xv) <= tol * (xv @ xv) * len(x), (S, x)


@FAST
@given(paper_model_and_state(), st.tuples(*[st.floats(-10, 10)] * 2))
def test_mdot_minus_2c_is_skew_symmetric_for_the_paper_arm(case, x):
    model, q, qd = case
    check_skew(model, q, qd, x)


@FAST
@given(chain_and_state(), st.lists(st.floats(-10, 10), min_size=4, max_size=4))
def test_mdot_minus_2c_is_skew_symmetric_for_3_and_4_link_chains(case, x):
    model, q, qd = case
    check_skew(model, q, qd, tuple(x[: model.n]))


def test_skew_check_detects_a_wrong_coriolis_sign():
    """The finite-difference check above is sharp enough to reject C with h's sign flipped."""
    q, qd = (0.4, 0.9), (1.3, -0.7)
    Mdot = mass_rate_fd(TWO, q, qd)
    C_wrong = -arr(TWO.coriolis(q, qd))
    S = Mdot - 2.0 * C_wrong
    assert np.abs(S + S.T).max() > 1e-2


@FAST
@given(st.one_of(paper_model_and_state(), chain_and_state()))
def test_terms_c_qd_equals_coriolis_matrix_times_qd(case):
    model, q, qd = case
    _, Cqd, _ = model.terms(q, qd)
    assert np.allclose(Cqd, arr(model.coriolis(q, qd)) @ arr(qd), rtol=1e-12, atol=1e-12)


# --- G = dP/dq, P and tip independently ------------------------------------------------------

@FAST
@given(st.one_of(paper_model_and_state(), chain_and_state()))
def test_gravity_is_the_gradient_of_the_potential(case):
    model, q, qd = case
    G = arr(model.terms(q, qd)[2])
    dP = grad_fd(model.potential, q)
    # floor: rounding of P's differences, ~2e-10 g sum(m) sum(l) at step 1e-6
    p = params(model)
    floor = 1e-8 * (1.0 + p.g * sum(p.m) * sum(p.l))
    assert np.allclose(G, dP, rtol=1e-7, atol=floor), (G, dP)


@FAST
@given(st.one_of(paper_model_and_state(), chain_and_state()))
def test_potential_is_g_times_sum_of_mass_times_com_height(case):
    model, q, _ = case
    p = params(model)
    P_ref = p.g * float(np.dot(p.m, com_positions(p, q)[:, 1]))
    assert model.potential(q) == pytest.approx(P_ref, rel=1e-12, abs=1e-12)


@FAST
@given(st.one_of(paper_model_and_state(), chain_and_state()))
def test_jacobian_is_the_derivative_of_the_tip_position(case):
    """Linear rows: d tip / dq; angular rows of a planar arm in x-y: about z, every joint 1."""
    model, q, _ = case
    J = arr(model.jacobian(q))
    dtip = grad_fd(model.tip, q).T  # 3 x n
    assert J.shape == (6, model.n)
    assert np.allclose(J[:3], dtip, rtol=1e-7, atol=1e-8 * sum(params(model).l))
    assert np.allclose(J[3:], [[0.0] * model.n, [0.0] * model.n, [1.0] * model.n], atol=1e-12)


@FAST
@given(st.one_of(paper_model_and_state(), chain_and_state()))
def test_tip_is_the_end_of_the_last_link(case):
    model, q, _ = case
    th = np.cumsum(q)
    l = arr(params(model).l)
    assert model.tip(q) == pytest.approx((l @ np.cos(th), l @ np.sin(th), 0.0), rel=1e-12,
                                         abs=1e-12)


@FAST
@given(chain_and_state(sizes=(2, 3, 4)))
def test_planar_points_run_from_the_base_to_the_tip_in_steps_of_link_length(case):
    model, q, _ = case
    l = params(model).l
    pts = np.array(planar_points(l, q))
    assert pts.shape == (model.n + 1, 2)
    assert np.array_equal(pts[0], [0.0, 0.0])
    assert np.allclose(pts[-1], model.tip(q)[:2], rtol=1e-12, atol=1e-12)
    assert np.allclose(np.hypot(*np.diff(pts, axis=0).T), l, rtol=1e-12)


@FAST
@given(st.one_of(paper_model_and_state(), chain_and_state()),
       st.lists(st.floats(-50, 50), min_size=6, max_size=6), st.booleans())
def test_tool_torques_are_j_transpose_times_the_wrench(case, wrench, local):
    """World axes: J^T W. Local axes: the wrench turned by the tip's angle (x along the link)."""
    model, q, _ = case
    W = arr(wrench)
    if local:
        c, s = math.cos(sum(q)), math.sin(sum(q))
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        W = np.concatenate([R @ W[:3], R @ W[3:]])
    want = arr(model.jacobian(q)).T @ W
    got = arr(model.tool_torques(q, tuple(wrench), local))
    assert np.allclose(got, want, rtol=1e-10, atol=1e-10)


@FAST
@given(st.one_of(paper_model_and_state(), chain_and_state()),
       st.lists(st.floats(-50, 50), min_size=4, max_size=4))
def test_bias_solve_and_inverse_agree_with_the_terms(case, a):
    """bias = (C qd, G); solve = M^-1 b; inverse = M a + C qd + G; loads = bias and J^T W."""
    model, q, qd = case
    a = tuple(a[: model.n])
    M, Cqd, G = (arr(x) for x in model.terms(q, qd))
    bC, bG = model.bias(q, qd)
    assert np.allclose(bC, Cqd, rtol=1e-12, atol=1e-12) and np.allclose(bG, G, rtol=1e-12,
                                                                       atol=1e-12)
    assert np.allclose(M @ arr(model.solve(q, a)), a, rtol=1e-10, atol=1e-10)
    W = (*a[:2], 0.5, -0.3, 0.2, 0.1)
    for local in (False, True):
        assert model.loads(q, qd, W, local) == (bC, bG, model.tool_torques(q, W, local))
    assert np.allclose(model.inverse(q, qd, a), M @ arr(a) + Cqd + G, rtol=1e-12, atol=1e-10)


# --- the two models agree, and the closed form is the sheet's --------------------------------

def close(a, b, tol=1e-12):
    a, b = arr(a), arr(b)
    assert a.shape == b.shape
    assert np.allclose(a, b, rtol=tol, atol=tol), (a, b)


@settings(max_examples=60, deadline=None)
@given(states(2))
def test_pinocchio_chain_with_paper_parameters_equals_two_link_closed_form(state):
    """The paper's arm built in code for Pinocchio: M, C qd, G (and all else) to 1e-12."""
    q, qd = state
    for a, b in zip(TWO.terms(q, qd), CHAIN2.terms(q, qd), strict=True):
        close(a, b)
    close(TWO.coriolis(q, qd), CHAIN2.coriolis(q, qd))
    close(TWO.jacobian(q), CHAIN2.jacobian(q))
    close(TWO.tip(q), CHAIN2.tip(q))
    close(TWO.potential(q), CHAIN2.potential(q))
    b = (1.3 * qd[0] - 0.2, 0.7 - qd[1])
    close(TWO.solve(q, b), CHAIN2.solve(q, b))
    close(TWO.inverse(q, qd, b), CHAIN2.inverse(q, qd, b))
    for local in (False, True):
        W = (0.3, -1.1, 0.4, 0.2, -0.5, 0.9)
        close(TWO.tool_torques(q, W, local), CHAIN2.tool_torques(q, W, local))


@settings(max_examples=60, deadline=None)
@given(states(2))
def test_two_link_closed_form_matches_equations_sheet(state):
    """M, C, G, J exactly as in docs/equations.md (with G1's m1 r1 correction)."""
    (q1, q2), (qd1, qd2) = state
    m1, m2 = PAPER.m
    l1, l2 = PAPER.l
    r1, r2 = PAPER.r
    I1, I2 = PAPER.I
    g = PAPER.g
    M11 = m1 * r1**2 + m2 * (l1**2 + r2**2 + 2 * l1 * r2 * math.cos(q2)) + I1 + I2
    M12 = m2 * (r2**2 + l1 * r2 * math.cos(q2)) + I2
    M22 = m2 * r2**2 + I2
    h = m2 * l1 * r2 * math.sin(q2)
    C = [[-h * qd2, -h * (qd1 + qd2)], [h * qd1, 0.0]]
    G = [(m1 * r1 + m2 * l1) * g * math.cos(q1) + m2 * r2 * g * math.cos(q1 + q2),
         m2 * r2 * g * math.cos(q1 + q2)]
    s1, s12 = math.sin(q1), math.sin(q1 + q2)
    J = [[-(l1 * s1 + l2 * s12), -l2 * s12],
         [l1 * math.cos(q1) + l2 * math.cos(q1 + q2), l2 * math.cos(q1 + q2)]]
    M_, Cqd_, G_ = TWO.terms((q1, q2), (qd1, qd2))
    close(M_, [[M11, M12], [M12, M22]])
    close(TWO.coriolis((q1, q2), (qd1, qd2)), C)
    close(Cqd_, arr(C) @ arr([qd1, qd2]))
    close(G_, G)
    close(arr(TWO.jacobian((q1, q2)))[:2], J)


def test_build_makes_the_two_link_closed_form_by_default_and_a_chain_on_request():
    assert isinstance(wiring.arm_model(config.load()), TwoLinkArm)
    chain = wiring.arm_model(config.load(None, ["arm.model=chain"]))
    assert isinstance(chain, pa.PinocchioArm)
    assert chain.joint_names == ("joint1", "joint2") and chain.tool_frame == "tip"


def test_wrong_link_count_raises_value_error():
    three = LinkParams(m=(1.0,) * 3, l=(1.0,) * 3, r=(0.5,) * 3, I=(0.1,) * 3, g=9.81)
    with pytest.raises(ValueError, match="2 links"):
        TwoLinkArm(three)
