"""Each of the 13 action spaces drives the simulated Panda as its definition says (1 kHz control)."""
from __future__ import annotations

import numpy as np
import pytest

from controller_node.spaces import ACTION_SPACES, make_controller, space_spec
from controller_node.config import ControllerConfig
from panda_common import panda_limits
from panda_common.panda_model import PandaKinematics
from sim_bridge.profiles import GAP, DynamicsProfile
from sim_bridge.simulation import PandaSim

pytestmark = pytest.mark.unit

POLICY_DT = 1 / 60
TICKS = 17  # 1 kHz ticks per policy step (60 Hz policy)
# The Panda's reflected rotor inertia (sim_bridge's gap profile). Without it
# (the nominal profile has none) the joint-1/joint-3 counter-rotation near
# q2 = 0 has so little inertia that libfranka's damping gains are unstable in
# discrete time; the real robot has it.
ROTOR = DynamicsProfile(name="rotor", armature=GAP.armature)


@pytest.fixture(scope="module")
def sim() -> PandaSim:
    return PandaSim("reach", seed=0, profile=ROTOR)


def run(sim: PandaSim, ctrl, action, steps: int, record=None) -> None:
    for _ in range(steps):
        ctrl.set_action(action, sim.q, sim.qd)
        for _ in range(TICKS):
            sim.step(ctrl.torque(sim.q, sim.qd, 1e-3))
        if record is not None:
            record(sim, ctrl)


def start(sim: PandaSim, name: str, **kwargs):
    sim.reset(0)
    ctrl = make_controller(name, POLICY_DT, **kwargs)
    ctrl.reset(sim.q, sim.qd)
    return ctrl


def test_there_are_13_spaces_with_documented_dimensions():
    assert len(ACTION_SPACES) == 13 and len(set(ACTION_SPACES)) == 13
    dims = {name: space_spec(name).dim for name in ACTION_SPACES}
    assert all(dims[n] == 7 for n in ACTION_SPACES if n.endswith(("JT", "JP", "JV")))
    assert all(dims[n] == 3 for n in ACTION_SPACES if n.endswith(("CP", "CV")))


def test_unknown_space_wrong_dimension_and_nan_are_rejected():
    with pytest.raises(ValueError, match="unknown action space"):
        make_controller("JA", POLICY_DT)
    ctrl = make_controller("JV", POLICY_DT)
    ctrl.reset(panda_limits.Q_NEUTRAL, np.zeros(7))
    with pytest.raises(ValueError, match="dimension 7"):
        ctrl.set_action(np.zeros(3), panda_limits.Q_NEUTRAL, np.zeros(7))
    with pytest.raises(ValueError, match="not finite"):
        ctrl.set_action([0, 0, np.nan, 0, 0, 0, 0], panda_limits.Q_NEUTRAL, np.zeros(7))
    with pytest.raises(ValueError, match="c must be positive"):
        make_controller("MI_JV", POLICY_DT, c=-1.0)


def test_jt_applies_the_scaled_torque(sim):
    ctrl = start(sim, "JT")
    a = np.array([0, 0, 0, 0, 0, 0, 0.25])
    ctrl.set_action(a, sim.q, sim.qd)
    tau = ctrl.torque(sim.q, sim.qd, 1e-3)
    np.testing.assert_allclose(tau, a * panda_limits.TAU_MAX)
    q0 = sim.q
    for _ in range(100):
        sim.step(ctrl.torque(sim.q, sim.qd, 1e-3))
    assert sim.q[6] - q0[6] > 0.05  # 3 N m on the wrist joint turns it forward


def test_jp_maps_zero_to_the_neutral_posture_and_the_ends_to_the_limits():
    spec = space_spec("JP")
    np.testing.assert_allclose(spec.scale(np.zeros(7)), panda_limits.Q_NEUTRAL)
    np.testing.assert_allclose(spec.scale(np.ones(7)), panda_limits.Q_MAX)
    np.testing.assert_allclose(spec.scale(-np.ones(7)), panda_limits.Q_MIN)
    # The other non-delta spaces keep the middle of their bounds at 0.
    cv = space_spec("CV")
    np.testing.assert_allclose(cv.scale(np.zeros(3)), 0.5 * (cv.low + cv.high))


def test_jp_reaches_the_scaled_position_and_differentiates_the_target_within_the_velocity_limit(sim):
    ctrl = start(sim, "JP")
    goal = panda_limits.Q_NEUTRAL + np.array([0.2, -0.1, 0.15, 0.2, -0.2, 0.1, 0.3])
    # a = 0 is Q_NEUTRAL; +-1 the limits, linearly on each side.
    n = panda_limits.Q_NEUTRAL
    a = np.where(goal >= n, (goal - n) / (panda_limits.Q_MAX - n), (goal - n) / (n - panda_limits.Q_MIN))
    assert np.all(np.abs(a) < 1)
    q_before = sim.q
    ctrl.set_action(a, sim.q, sim.qd)
    q_d, qd_d = ctrl.raw_targets
    np.testing.assert_allclose(q_d, goal, atol=1e-12)
    difference = (goal - q_before) / POLICY_DT
    assert np.any(np.abs(difference) > panda_limits.QD_MAX)  # this jump is faster than the arm can go
    np.testing.assert_allclose(qd_d, np.clip(difference, -panda_limits.QD_MAX, panda_limits.QD_MAX), atol=1e-9)
    run(sim, ctrl, a, 90)
    np.testing.assert_allclose(sim.q, goal, atol=0.01)
    # A small step is differentiated as it is.
    a_small = a + 0.002
    q_d_before = ctrl.raw_targets[0]
    ctrl.set_action(a_small, sim.q, sim.qd)
    q_d, qd_d = ctrl.raw_targets
    assert np.all(np.abs(qd_d) < panda_limits.QD_MAX)
    np.testing.assert_allclose(qd_d, (q_d - q_d_before) / POLICY_DT, atol=1e-9)


def test_oi_jp_differentiates_its_target_unclipped(sim):
    # The delta spaces keep the thesis's plain difference (their shipped policies learned with it).
    ctrl = start(sim, "OI_JP")
    q_d_before = ctrl.raw_targets[0]
    lagging = sim.q - 0.2  # the arm measured 0.2 rad behind its last target: OI starts from the measurement
    ctrl.set_action(np.zeros(7), lagging, sim.qd)
    q_d, qd_d = ctrl.raw_targets
    np.testing.assert_allclose(qd_d, (q_d - q_d_before) / POLICY_DT, atol=1e-9)
    assert np.any(np.abs(qd_d) > panda_limits.QD_MAX)


def test_jv_constant_action_reaches_the_scaled_velocity(sim):
    ctrl = start(sim, "JV")
    a = np.zeros(7)
    a[0] = 0.2
    run(sim, ctrl, a, 30)
    assert sim.qd[0] == pytest.approx(0.2 * ctrl.config.velocity_scale * panda_limits.QD_MAX[0], rel=0.03)
    assert np.all(np.abs(sim.qd[1:]) < 0.03)


def test_jv_zero_action_holds_position(sim):
    ctrl = start(sim, "JV")
    q0 = sim.q
    run(sim, ctrl, np.zeros(7), 60)
    np.testing.assert_allclose(sim.q, q0, atol=1e-3)


def test_cp_reaches_a_cartesian_target_within_1cm_holding_orientation(sim):
    ctrl = start(sim, "CP")
    low, high = space_spec("CP").low, space_spec("CP").high
    target = np.array([0.50, 0.15, 0.30])
    a = 2 * (target - low) / (high - low) - 1
    rotation0 = sim.tcp_rotation()
    run(sim, ctrl, a, 150)
    assert np.linalg.norm(sim.tcp_position() - target) < 0.01
    assert np.abs(sim.tcp_rotation() - rotation0).max() < 0.02


def test_cv_constant_action_moves_the_tcp_at_the_scaled_speed(sim):
    ctrl = start(sim, "CV")
    a = np.array([0.0, 0.4, 0.0])  # 0.2 m/s along +y
    velocities = []
    run(sim, ctrl, a, 45, record=lambda s, c: velocities.append(s.tcp_position()))
    v = (velocities[-1] - velocities[-16]) / (15 * POLICY_DT)
    np.testing.assert_allclose(v, [0.0, 0.2, 0.0], atol=0.01)


def test_oi_jp_targets_offset_the_measured_position(sim):
    ctrl = start(sim, "OI_JP")
    a = np.array([0.5, 0, 0, 0, 0, 0, -0.5])
    run(sim, ctrl, a, 5)
    q = sim.q
    ctrl.set_action(a, q, sim.qd)
    np.testing.assert_allclose(ctrl.control_target, q + panda_limits.QD_MAX * a * POLICY_DT)
    run(sim, ctrl, a, 30)
    assert sim.q[0] - panda_limits.Q_NEUTRAL[0] > 0.1 and sim.q[6] - panda_limits.Q_NEUTRAL[6] < -0.1


def test_mi_jp_targets_integrate_and_clip_at_the_joint_limit(sim):
    ctrl = start(sim, "MI_JP")
    a = np.zeros(7)
    a[0] = 1.0
    q0 = sim.q
    run(sim, ctrl, a, 10)
    assert ctrl.control_target[0] == pytest.approx(q0[0] + 10 * panda_limits.QD_MAX[0] * POLICY_DT)
    np.testing.assert_allclose(ctrl.control_target[1:], q0[1:])
    assert sim.q[0] > q0[0] + 0.25
    # Without physics: the target saturates at Q_MAX.
    for _ in range(200):
        ctrl.set_action(a, sim.q, sim.qd)
    assert ctrl.control_target[0] == panda_limits.Q_MAX[0]


def test_oi_jv_targets_offset_the_measured_velocity(sim):
    ctrl = start(sim, "OI_JV")
    a = np.zeros(7)
    a[3] = -1.0
    run(sim, ctrl, a, 6)
    qd = sim.qd
    ctrl.set_action(a, sim.q, qd)
    bound = ctrl.config.joint_velocity_limit
    expected = np.clip(qd + panda_limits.QDD_MAX * a * POLICY_DT, -bound, bound)
    np.testing.assert_allclose(ctrl.control_target, expected)
    assert sim.qd[3] < -0.5  # it keeps accelerating joint 4


def test_mi_jv_targets_integrate_clip_and_drive_the_joint(sim):
    ctrl = start(sim, "MI_JV", c=3.0)
    a = np.zeros(7)
    a[4] = 1.0
    run(sim, ctrl, a, 12)
    assert ctrl.control_target[4] == pytest.approx(12 * 3.0 * POLICY_DT)
    assert sim.qd[4] == pytest.approx(0.6, abs=0.08)
    for _ in range(200):
        ctrl.set_action(a, sim.q, sim.qd)
    assert ctrl.control_target[4] == ctrl.config.joint_velocity_limit[4]


def test_oi_cp_moves_the_tcp_by_c_a_dt_per_step(sim):
    ctrl = start(sim, "OI_CP")
    x0 = sim.tcp_position()
    a = np.array([0.0, 0.0, -1.0])
    run(sim, ctrl, a, 59)
    x = PandaKinematics().forward(sim.q)[0]  # MuJoCo's site lags the last step
    ctrl.set_action(a, sim.q, sim.qd)
    np.testing.assert_allclose(ctrl.control_target, x + [0, 0, -0.5 * POLICY_DT], atol=1e-9)
    # Each target lies c dt = 8.3 mm below the measured TCP, so the CP law
    # moves it at cartesian_gain * c * dt = 3.3 cm/s: 3.3 cm in 1 s.
    assert x0[2] - sim.tcp_position()[2] == pytest.approx(4.0 * 0.5 * POLICY_DT, rel=0.15)
    assert abs(sim.tcp_position()[0] - x0[0]) < 0.01 and abs(sim.tcp_position()[1] - x0[1]) < 0.01


def test_mi_cp_target_integrates_clips_to_the_box_and_is_reached(sim):
    ctrl = start(sim, "MI_CP")
    spec = space_spec("MI_CP")
    x0 = sim.tcp_position()
    run(sim, ctrl, np.array([0.0, -1.0, 0.0]), 20)
    np.testing.assert_allclose(ctrl.control_target, x0 + [0, -20 * 0.5 * POLICY_DT, 0], atol=1e-9)
    run(sim, ctrl, np.array([0.0, -1.0, 0.0]), 60)
    assert ctrl.control_target[1] == spec.low[1]
    run(sim, ctrl, np.zeros(3), 60)
    np.testing.assert_allclose(sim.tcp_position(), [x0[0], spec.low[1], x0[2]], atol=0.01)


def test_oi_cv_and_mi_cv_accelerate_the_tcp(sim):
    for name in ("OI_CV", "MI_CV"):
        ctrl = start(sim, name, velocity_scale=1.0)  # joints fast enough for 0.5 m/s along x
        a = np.array([1.0, 0.0, 0.0])
        positions = []
        run(sim, ctrl, a, 30, record=lambda s, c: positions.append(s.tcp_position()))
        speed = (positions[-1][0] - positions[-2][0]) / POLICY_DT
        if name == "MI_CV":  # 30 steps of c dt = 5/60 m/s, clipped at 0.5 m/s
            assert ctrl.control_target[0] == pytest.approx(0.5)
            assert speed == pytest.approx(0.5, abs=0.05)
        else:
            assert speed > 0.15
        assert abs(positions[-1][1] - positions[0][1]) < 0.01


@pytest.mark.parametrize("name", ACTION_SPACES)
def test_every_space_runs_at_120_hz_and_with_the_safety_layer(name):
    """The library works at any rate: 120 Hz (training) and 1 kHz with the safety layer."""
    sim = PandaSim("reach", seed=1, profile=ROTOR)
    spec = space_spec(name)
    a = np.random.default_rng(3).uniform(-0.3, 0.3, spec.dim)
    for safety, ticks, dt in ((False, 2, 1 / 120), (True, 17, 1e-3)):
        sim.reset(1)
        ctrl = make_controller(name, POLICY_DT, safety=safety)
        ctrl.reset(sim.q, sim.qd)
        for _ in range(20):
            ctrl.set_action(a if name != "JT" else 0.02 * a, sim.q, sim.qd)
            for _ in range(ticks):
                tau = ctrl.torque(sim.q, sim.qd, dt)
                assert np.all(np.abs(tau) <= panda_limits.TAU_MAX + 1e-9)
                for _ in range(int(round(dt / 1e-3))):
                    sim.step(tau)
        assert np.all(np.isfinite(sim.q))
        assert np.all(np.abs(sim.qd) < 2 * panda_limits.QD_MAX)
        if safety and name != "JT":
            _, qd_cmd = ctrl.targets
            assert np.all(np.abs(qd_cmd) <= panda_limits.QD_MAX * (1 + 1e-9))


def test_libfranka_rate_limiter_refuses_ticks_longer_than_2_ms():
    ctrl = make_controller("JV", POLICY_DT, safety=True, rate_limiter="libfranka")
    ctrl.reset(panda_limits.Q_NEUTRAL, np.zeros(7))
    with pytest.raises(ValueError, match="at most 2.0 ms"):
        ctrl.torque(panda_limits.Q_NEUTRAL, np.zeros(7), 1 / 120)


def test_hold_targets_the_current_position_with_zero_velocity(sim):
    ctrl = start(sim, "JV")
    a = np.zeros(7)
    a[1] = 0.3
    run(sim, ctrl, a, 10)
    ctrl.hold(sim.q, sim.qd)
    q_hold = sim.q
    for _ in range(1500):
        sim.step(ctrl.torque(sim.q, sim.qd, 1e-3))
    assert ctrl.holding
    np.testing.assert_allclose(ctrl.targets[1], 0.0)
    np.testing.assert_allclose(sim.q, q_hold, atol=0.02)
    assert np.all(np.abs(sim.qd) < 1e-2)


def test_config_validation_gives_clear_errors():
    with pytest.raises(ValueError, match="stiffness needs 7 values"):
        ControllerConfig(stiffness=[1.0, 2.0])
    with pytest.raises(ValueError, match="workspace_high"):
        ControllerConfig(workspace_low=[0, 0, 0], workspace_high=[1, -1, 1])
    with pytest.raises(ValueError, match="velocity_scale"):
        ControllerConfig(velocity_scale=1.5)
