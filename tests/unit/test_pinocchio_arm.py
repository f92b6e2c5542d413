"""Arms through Pinocchio: the paper's arm as a URDF equals the closed form, the Panda obeys the
mechanics (M symmetric positive definite, M' - 2C skew, energy conserved), continuous joints map
to angles, and a model that cannot be built says which setting is wrong."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from etc_cosim import config
from etc_cosim.core.arm import TwoLinkArm
from etc_cosim.plant.dynamics import TrueArm
from etc_cosim.shell import wiring

pa = pytest.importorskip("etc_cosim.core.pinocchio_arm")   # the robots extra

SC = config.load()
H = SC.run.period_s
TWO = TwoLinkArm(wiring.arm_params(SC))
PANDA = pa.from_robot("panda")

angle = st.floats(-math.pi, math.pi, allow_nan=False)
rate = st.floats(-3.0, 3.0, allow_nan=False)


def arr(a):
    return np.asarray(a, dtype=float)


def table1_urdf(p) -> str:
    """The paper's arm as a URDF: planar in x-z, joint axes 0 -1 0 (so +q turns x towards z, as
    the closed form turns x towards y), centre of mass at r_i on the link's x axis, every
    diagonal inertia I_i; the URDF's gravity is -z, the closed form's -y."""
    links, joints = [], []
    for i in range(2):
        links.append(f'<link name="link{i + 1}"><inertial><origin xyz="{p.r[i]} 0 0"/>'
                     f'<mass value="{p.m[i]}"/><inertia ixx="{p.I[i]}" iyy="{p.I[i]}" '
                     f'izz="{p.I[i]}" ixy="0" ixz="0" iyz="0"/></inertial></link>')
        parent = "base" if i == 0 else "link1"
        x = 0.0 if i == 0 else p.l[0]
        joints.append(f'<joint name="joint{i + 1}" type="revolute"><parent link="{parent}"/>'
                      f'<child link="link{i + 1}"/><origin xyz="{x} 0 0"/><axis xyz="0 -1 0"/>'
                      f'<limit lower="-10" upper="10" effort="1000" velocity="100"/></joint>')
    tip = (f'<link name="tip"/><joint name="tip_joint" type="fixed"><parent link="link2"/>'
           f'<child link="tip"/><origin xyz="{p.l[1]} 0 0"/></joint>')
    return ('<robot name="paper"><link name="base"/>' + "".join(links) + "".join(joints) + tip
            + "</robot>")


pytestmark = pytest.mark.xdist_group("pinocchio_arm")   # its module fixture: once, on one worker


@pytest.fixture(scope="module")
def paper_urdf(tmp_path_factory):
    path = tmp_path_factory.mktemp("urdf") / "paper.urdf"
    path.write_text(table1_urdf(wiring.arm_params(SC)))
    return pa.from_urdf(path)


def close(a, b, tol=1e-12):
    a, b = arr(a), arr(b)
    assert a.shape == b.shape
    assert np.allclose(a, b, rtol=tol, atol=tol * max(1.0, np.abs(b).max())), (a, b)


@settings(max_examples=60, deadline=None)
@given(st.tuples(angle, angle), st.tuples(rate, rate))
def test_the_papers_arm_as_a_urdf_equals_the_closed_form(paper_urdf, q, qd):
    assert paper_urdf.joint_names == ("joint1", "joint2") and paper_urdf.tool_frame == "tip"
    for a, b in zip(paper_urdf.terms(q, qd), TWO.terms(q, qd), strict=True):
        close(a, b)
    close(paper_urdf.coriolis(q, qd), TWO.coriolis(q, qd))
    close(paper_urdf.potential(q), TWO.potential(q))


# --- the Panda --------------------------------------------------------------------------------

READY = (0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785)
panda_q = st.tuples(*[st.floats(-0.8, 0.8)] * 7).map(
    lambda d: tuple(r + x for r, x in zip(READY, d, strict=True)))
panda_qd = st.tuples(*[rate] * 7)


def test_the_panda_has_its_7_arm_joints_and_the_gripper_locked():
    assert PANDA.n == 7
    assert PANDA.joint_names == tuple(f"panda_joint{i}" for i in range(1, 8))
    assert PANDA.locked == ("panda_finger_joint1", "panda_finger_joint2")
    assert PANDA.tool_frame == "panda_hand_tcp"


@settings(max_examples=40, deadline=None)
@given(panda_q, panda_qd)
def test_panda_mass_matrix_is_symmetric_positive_definite(q, qd):
    M = arr(PANDA.terms(q, qd)[0])
    assert np.array_equal(M, M.T)
    assert np.linalg.eigvalsh(M).min() > 0.0
    np.linalg.cholesky(M)


@settings(max_examples=40, deadline=None)
@given(panda_q, panda_qd, st.lists(st.floats(-10, 10), min_size=7, max_size=7))
def test_panda_mdot_minus_2c_is_skew_symmetric(q, qd, x):
    s = 1e-6
    qp = tuple(a + s * b for a, b in zip(q, qd, strict=True))
    qm = tuple(a - s * b for a, b in zip(q, qd, strict=True))
    Mdot = (arr(PANDA.terms(qp, qd)[0]) - arr(PANDA.terms(qm, qd)[0])) / (2 * s)
    S = Mdot - 2.0 * arr(PANDA.coriolis(q, qd))
    tol = 1e-6 * max(np.abs(Mdot).max(), 1e-3) + 1e-8 * np.abs(arr(PANDA.terms(q, qd)[0])).max()
    assert np.abs(S + S.T).max() <= tol
    xv = arr(x)
    assert abs(xv @ S @ xv) <= tol * (xv @ xv) * 7


def test_the_skew_check_rejects_a_coriolis_matrix_of_the_wrong_sign():
    """Control for the check above: -C instead of C breaks the skew symmetry (C^T would not:
    M' = C + C^T)."""
    q, qd = READY, (1.0, -0.5, 0.8, 0.3, -1.2, 0.7, 0.4)
    s = 1e-6
    qp = tuple(a + s * b for a, b in zip(q, qd, strict=True))
    qm = tuple(a - s * b for a, b in zip(q, qd, strict=True))
    Mdot = (arr(PANDA.terms(qp, qd)[0]) - arr(PANDA.terms(qm, qd)[0])) / (2 * s)
    S = Mdot + 2.0 * arr(PANDA.coriolis(q, qd))
    assert np.abs(S + S.T).max() > 1e-3


def energy(model, q, qd):
    return 0.5 * float(arr(qd) @ arr(model.terms(q, qd)[0]) @ arr(qd)) + model.potential(q)


def test_unforced_undamped_panda_conserves_energy_to_1e_6_relative_over_5_s():
    arm = TrueArm(PANDA, None)
    q, qd = READY, (1.0, -0.8, 0.6, 0.9, -1.2, 1.0, 0.5)
    zero = (0.0,) * 7
    K0 = energy(PANDA, q, qd) - PANDA.potential(q)
    E0 = energy(PANDA, q, qd)
    worst, moved = 0.0, 0.0
    for k in range(round(5.0 / H)):
        q, qd = arm.step(k * H, q, qd, zero, H, 1)
        if k % 10 == 9:
            worst = max(worst, abs(energy(PANDA, q, qd) - E0))
            moved = max(moved, abs(PANDA.potential(q) - PANDA.potential(READY)))
    assert moved > 0.1 * K0              # a real swing: energy passed between K and P
    assert worst <= 1e-6 * abs(E0), worst / abs(E0)


def test_pinocchio_results_do_not_depend_on_the_order_of_calls():
    """The model keeps the last configuration and Cholesky factors: any order gives the same."""
    rng = np.random.default_rng(7)
    states = [tuple((arr(READY) + rng.uniform(-0.5, 0.5, 7)).tolist()) for _ in range(4)]
    b = tuple(rng.normal(size=7).tolist())
    fresh = {i: pa.from_robot("panda").solve(q, b) for i, q in enumerate(states)}
    for i in rng.integers(0, 4, 40):
        q = states[i]
        PANDA.inverse(q, b, b)
        assert PANDA.solve(q, b) == fresh[i]
        PANDA.terms(states[(i + 1) % 4], b)
        assert PANDA.solve(q, b) == fresh[i]


def test_a_continuous_joint_is_an_angle_whose_gravity_is_the_gradient_of_the_potential():
    kinova = pa.from_robot("kinova")         # joints 1, 4 and 6 are continuous (cos, sin)
    assert kinova.n == 6 and kinova.model.nq == 9
    q = (0.3, 2.9, 1.2, 0.7, 2.5, -0.4)
    G = arr(kinova.bias(q, (0.0,) * 6)[1])
    s = 1e-6
    dP = [(kinova.potential(tuple(x + s * (i == j) for j, x in enumerate(q)))
           - kinova.potential(tuple(x - s * (i == j) for j, x in enumerate(q)))) / (2 * s)
          for i in range(6)]
    assert np.allclose(G, dP, rtol=1e-6, atol=1e-7)


# --- the disturbance at the tool frame, on the paper's arm ---------------------------------

@settings(max_examples=40, deadline=None)
@given(st.tuples(angle, angle), st.tuples(rate, rate), st.floats(0.0, 40.0))
def test_the_disturbed_plant_on_the_chain_equals_the_closed_form(q, qd, t):
    """(3)-(4) with the force at the tool frame reduce to the paper's on both models."""
    dist = wiring.disturbance(SC)
    chain = wiring.arm_model(config.load(None, ["arm.model=chain"]))
    tau = (3.0 * qd[0] - 1.0, 0.5 + qd[1])
    for a, b in zip(TrueArm(chain, dist).accel(t, q, qd, tau), TrueArm(TWO, dist).accel(t, q, qd,
                                                                                         tau),
                    strict=True):
        close(a, b, 1e-11)


# --- what cannot be built -----------------------------------------------------------------

def test_a_missing_or_unreadable_urdf_names_the_setting(tmp_path):
    with pytest.raises(pa.ArmError, match=r"arm\.urdf = '.*nothere\.urdf': no such file"):
        pa.from_urdf(tmp_path / "nothere.urdf")
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'/><joint name='j' type='revolute'>")
    with pytest.raises(pa.ArmError, match=r"arm\.urdf = '.*bad\.urdf': not a URDF"):
        pa.from_urdf(bad)


@pytest.mark.parametrize(("call", "pattern"), [
    (lambda: pa.from_robot("pandas"), r"arm\.robot = 'pandas': unknown robot \(known: .*panda"),
    (lambda: pa.from_robot("panda", tool_frame="hand"), r"arm\.tool_frame = 'hand': no such"),
    (lambda: pa.from_robot("ur5", joints=("elbow",)), r"arm\.joints = \('elbow',\): no joint"),
], ids=["robot", "tool_frame", "joints"])
def test_what_cannot_be_built_names_the_setting_and_the_value(call, pattern):
    with pytest.raises(pa.ArmError, match=pattern):
        call()


def test_controlled_joints_can_be_chosen_and_the_rest_are_locked():
    ur = pa.from_robot("ur5", joints=("shoulder_lift_joint", "elbow_joint"))
    assert ur.joint_names == ("shoulder_lift_joint", "elbow_joint")
    assert set(ur.locked) == {"shoulder_pan_joint", "wrist_1_joint", "wrist_2_joint",
                              "wrist_3_joint"}


def test_joint_limits_are_the_urdfs_own_and_none_where_it_gives_none():
    panda = pa.from_robot("panda").joint_limits()
    assert panda.effort == (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)
    assert panda.velocity == (2.175,) * 4 + (2.61,) * 3
    assert panda.lower[3] == -3.0718 and panda.upper[3] == -0.0698
    kinova = pa.from_robot("kinova").joint_limits()       # continuous joints: no range
    assert kinova.lower[0] is None and kinova.upper[0] is None and kinova.effort[0] == 40.0
    assert kinova.lower[1] is not None
    bare = pa.from_robot("double_pendulum").joint_limits()  # a URDF without <limit> values
    assert bare.effort == bare.velocity == bare.lower == bare.upper == (None, None)
