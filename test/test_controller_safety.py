"""The deployment safety layer: rate limiter (property test, tracking), low-pass -3 dB point, torque limits,
and how the controller feeds it (position and velocity spaces, holds)."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from controller_node.spaces import make_controller
from controller_node.safety import (JointRateLimiter, LowPassFilter, RuckigRateLimiter, TorqueLimiter,
                                   max_rate_limiter_dt)
from panda_common import panda_limits

pytestmark = pytest.mark.unit

DT = 1e-3
TOL = 1 + 1e-6  # floating-point slack on the finite differences


def derivatives(positions: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Velocity, acceleration and jerk of a sampled trajectory, by backward differences."""
    v = np.diff(positions, axis=0) / dt
    a = np.diff(v, axis=0) / dt
    return v, a, np.diff(a, axis=0) / dt


def assert_within_limits(positions: np.ndarray, dt: float) -> None:
    v, a, j = derivatives(positions, dt)
    assert np.all(np.abs(v) <= panda_limits.QD_MAX * TOL), np.abs(v).max(axis=0)
    assert np.all(np.abs(a) <= panda_limits.QDD_MAX * TOL), np.abs(a).max(axis=0)
    assert np.all(np.abs(j) <= panda_limits.QDDD_MAX * TOL), np.abs(j).max(axis=0)


# Commands: a random walk of jumps, holds and ramps, all far beyond the limits.
segment = st.tuples(st.integers(1, 60), arrays(np.float64, 7, elements=st.floats(-3.0, 3.0)),
                    st.sampled_from(["jump", "ramp"]))


@pytest.mark.parametrize("limiter_class", [RuckigRateLimiter, JointRateLimiter])
@settings(max_examples=40, deadline=None)
@given(segments=st.lists(segment, min_size=1, max_size=8), dt=st.sampled_from([1e-3, 5e-4, 2e-3]))
def test_rate_limited_targets_never_exceed_velocity_acceleration_and_jerk_limits(limiter_class, segments, dt):
    start = panda_limits.Q_NEUTRAL.copy()
    limiter = limiter_class(start)
    commands, last = [], start
    for length, target, shape in segments:
        for k in range(1, length + 1):
            commands.append(target if shape == "jump" else last + (target - last) * k / length)
        last = target
    out = [start] + [limiter(c, dt)[0] for c in commands]
    assert_within_limits(np.array([start, start] + out), dt)


@pytest.mark.parametrize("rate_limiter", ["ruckig", "libfranka"])
@settings(max_examples=20, deadline=None)
@given(actions=st.lists(arrays(np.float64, 7, elements=st.floats(-1.0, 1.0)), min_size=2, max_size=10))
def test_controller_with_safety_commands_feasible_targets_for_any_jp_actions(rate_limiter, actions):
    """JP is the worst case (a target jump every policy step); the safety layer smooths it."""
    ctrl = make_controller("JP", 1 / 60, safety=True, rate_limiter=rate_limiter)
    q = panda_limits.Q_NEUTRAL.copy()
    ctrl.reset(q, np.zeros(7))
    commanded = [q, q]
    for a in actions:
        ctrl.set_action(a, q, np.zeros(7))
        for _ in range(17):
            ctrl.torque(q, np.zeros(7), DT)
            commanded.append(ctrl.targets[0])
    assert_within_limits(np.array(commanded), DT)


@pytest.mark.parametrize("dt", [1e-3, 1 / 120])
def test_ruckig_filter_settles_on_a_reachable_target(dt):
    limiter = RuckigRateLimiter(np.zeros(7))
    target = np.full(7, 0.5)
    for _ in range(int(3.0 / dt)):
        p, v = limiter(target, dt)
    assert limiter.failures == 0
    np.testing.assert_allclose(p, target, atol=1e-6)
    np.testing.assert_allclose(v, 0.0, atol=1e-6)


def test_ruckig_filter_tracks_a_target_that_moves_away_from_rest_without_backing_up():
    """Replanning to reach the target *state* every tick drove a joint backwards here (the old filter)."""
    limiter, lowpass = RuckigRateLimiter(np.zeros(7)), LowPassFilter(5.0, np.zeros(7))
    speed = 0.5 * panda_limits.QD_MAX
    velocities, errors = [], []
    for k in range(1, 1501):
        previous = lowpass.value
        smoothed = lowpass(speed * k * DT, DT)
        p, v = limiter(smoothed, DT, (smoothed - previous) / DT)
        velocities.append(v)
        errors.append(np.abs(smoothed - p))
    assert np.min(velocities) > -1e-9
    assert np.max(errors[-500:]) < 1.01 * np.max(speed) * DT  # a feasible ramp: one sample behind


@pytest.mark.parametrize("limiter_class", [RuckigRateLimiter, JointRateLimiter])
def test_rate_limiter_follows_a_velocity_command_within_the_limits(limiter_class):
    limiter = limiter_class(np.zeros(7))
    command = np.array([1.0, -1.0, 2.0, -2.0, 2.5, -2.5, 0.5])
    positions = [np.zeros(7), np.zeros(7)]
    smooth = LowPassFilter(5.0, np.zeros(7))  # libfranka's velocity commands are low-passed first
    for _ in range(1000):
        p, v = limiter(None, DT, smooth(command, DT))
        positions.append(p)
    assert_within_limits(np.array(positions), DT)
    np.testing.assert_allclose(v, command, atol=1e-3)
    with pytest.raises(ValueError, match="commanded position or velocity"):
        limiter(None, DT)


def test_ruckig_filter_settles_on_a_far_target_without_overshoot():
    limiter = RuckigRateLimiter(np.zeros(7))
    target = np.array([2.0, -2.0, 1.0, -1.0, 0.3, -0.3, 2.5])
    positions = np.array([limiter(target, DT)[0] for _ in range(4000)])
    overshoot = np.max(np.sign(target) * (positions - target), axis=0)
    assert np.all(overshoot < 1e-3), overshoot
    np.testing.assert_allclose(positions[-1], target, atol=1e-6)


def run_jv(ctrl, actions: list[np.ndarray], q: np.ndarray, ticks: int = 17):
    """Policy steps of ``ticks`` 1 ms ticks on a robot that does not move (the worst case for windup)."""
    raw, cmd = [], []
    for a in actions:
        ctrl.set_action(a, q, np.zeros(7))
        for _ in range(ticks):
            ctrl.torque(q, np.zeros(7), DT)
            raw.append(ctrl.raw_targets[0])
            cmd.append(ctrl.targets)
    return np.array(raw), cmd


def test_velocity_space_safety_layer_does_not_wind_up():
    """JV: what the limits hold back is not piled up ahead of the arm to be paid out after a reversal."""
    ctrl = make_controller("JV", 1 / 60, safety=True)
    q = panda_limits.Q_NEUTRAL.copy()
    ctrl.reset(q, np.zeros(7))
    forward, back = [np.ones(7)] * 6, [-np.ones(7)] * 12
    raw, cmd = run_jv(ctrl, forward + back, q)
    q_cmd = np.array([c[0] for c in cmd])
    qd_cmd = np.array([c[1] for c in cmd])
    np.testing.assert_allclose(raw, q_cmd)  # the space integrates from what was commanded
    assert_within_limits(np.vstack([q, q, q_cmd]), DT)
    bound = ctrl.config.joint_velocity_limit
    assert np.all(np.abs(qd_cmd) <= bound + 1e-6)  # the old layer overshot it by 13 %
    reversal = 6 * 17
    assert np.min(qd_cmd[:reversal]) > -1e-9  # and backed up before going forward
    turned = np.argmax(qd_cmd[reversal:] < 0, axis=0)
    assert np.all(qd_cmd[reversal:][turned, range(7)] < 0)
    # braking at the acceleration limit (plus the low-pass and the jerk ramp), not later
    assert np.all(turned * DT < bound / panda_limits.QDD_MAX + 0.03), turned


def test_velocity_space_safety_layer_stops_at_the_joint_limits():
    """A joint that follows its command is braked onto its limit; the command never passes it."""
    ctrl = make_controller("JV", 1 / 60, safety=True)
    q = panda_limits.Q_MAX - 0.3
    ctrl.reset(q, np.zeros(7))
    q_cmd = []
    for _ in range(180):
        ctrl.set_action(np.ones(7), q, np.zeros(7))
        for _ in range(17):
            ctrl.torque(q, np.zeros(7), DT)
            q = ctrl.targets[0]  # a robot that tracks what it is commanded
            q_cmd.append(q)
    q_cmd = np.array(q_cmd)
    assert np.all(q_cmd <= panda_limits.Q_MAX + 1e-9), (q_cmd - panda_limits.Q_MAX).max(axis=0)
    np.testing.assert_allclose(q_cmd[-1], panda_limits.Q_MAX, atol=1e-3)
    np.testing.assert_allclose(ctrl.targets[1], 0.0, atol=1e-2)


def test_a_loaded_joint_far_from_its_limit_keeps_its_velocity_command():
    """Braking looks at the measured joint: a command that runs ahead of a joint held back by a load
    (a lifted pot under the kv law) reaches the limit long before the joint and must not stop it."""
    ctrl = make_controller("JV", 1 / 60, safety=True)
    q = panda_limits.Q_NEUTRAL.copy()
    ctrl.reset(q, np.zeros(7))
    distance = panda_limits.Q_MAX - q
    _, cmd = run_jv(ctrl, [np.ones(7)] * 300, q)  # 5 s at 0.5 QD_MAX: more than any joint's distance
    q_cmd = np.array([c[0] for c in cmd])
    assert np.all(q_cmd <= panda_limits.Q_MAX + 1e-9)
    np.testing.assert_allclose(q_cmd[-1], panda_limits.Q_MAX)  # the command stops at the limit, ...
    assert np.all(distance > 0.5)
    np.testing.assert_allclose(cmd[-1][1], ctrl.config.joint_velocity_limit, rtol=1e-3)  # ... the velocity goes on


@pytest.mark.parametrize("space", ["JV", "JP"])
def test_a_hold_with_the_safety_layer_brakes_onto_the_held_position(space):
    ctrl = make_controller(space, 1 / 60, safety=True)
    q = panda_limits.Q_NEUTRAL.copy()
    ctrl.reset(q, np.zeros(7))
    _, cmd = run_jv(ctrl, [0.5 * np.ones(7)] * 10, q)
    moving = cmd[-1][0]
    assert np.max(np.abs(cmd[-1][1])) > 0.1  # it was moving when the hold came
    ctrl.hold(moving, np.zeros(7))
    held = []
    for _ in range(1000):
        ctrl.torque(q, np.zeros(7), DT)
        held.append(ctrl.targets[0])
    held = np.array(held)
    assert_within_limits(np.vstack([cmd[-2][0], cmd[-1][0], held]), DT)
    np.testing.assert_allclose(held[-1], moving, atol=1e-4)
    np.testing.assert_allclose(ctrl.targets[1], 0.0, atol=1e-3)


def test_libfranka_limiter_refuses_samples_beyond_its_guarantee():
    assert max_rate_limiter_dt() == pytest.approx(2e-3)
    with pytest.raises(ValueError, match="sample time"):
        JointRateLimiter(np.zeros(7))(np.ones(7), 1 / 120)


def lowpass_gain_at(frequency: float, cutoff: float, dt: float) -> float:
    filt = LowPassFilter(cutoff, np.zeros(1))
    t = np.arange(0, 4.0, dt)
    x = np.sin(2 * np.pi * frequency * t)
    y = np.array([filt(np.array([xi]), dt)[0] for xi in x])
    settled = t > 2.0
    return float(np.max(np.abs(y[settled])) / np.max(np.abs(x[settled])))


@pytest.mark.parametrize("cutoff", [5.0, 2.0])
def test_lowpass_is_3db_down_at_the_cutoff_within_10_percent(cutoff):
    frequencies = np.linspace(0.5 * cutoff, 1.5 * cutoff, 41)
    gains = np.array([lowpass_gain_at(f, cutoff, DT) for f in frequencies])
    assert np.all(np.diff(gains) < 0)
    f_3db = float(np.interp(-1 / np.sqrt(2), -gains, frequencies))
    assert f_3db == pytest.approx(cutoff, rel=0.10)
    assert lowpass_gain_at(cutoff / 20, cutoff, DT) > 0.99


def test_lowpass_rejects_a_non_positive_cutoff():
    with pytest.raises(ValueError, match="cutoff"):
        LowPassFilter(0.0, np.zeros(7))


@settings(max_examples=50, deadline=None)
@given(torques=st.lists(arrays(np.float64, 7, elements=st.floats(-500.0, 500.0)), min_size=1, max_size=50))
def test_torques_are_saturated_and_rate_limited(torques):
    limiter = TorqueLimiter(rate_limit=True)
    out = [np.zeros(7)] + [limiter(t, DT) for t in torques]
    out = np.array(out)
    assert np.all(np.abs(out) <= panda_limits.TAU_MAX)
    assert np.all(np.abs(np.diff(out, axis=0)) <= panda_limits.TAU_RATE_MAX * DT * TOL)


def test_saturation_without_the_rate_limit():
    limiter = TorqueLimiter(rate_limit=False)
    np.testing.assert_allclose(limiter(np.full(7, 1e3), DT), panda_limits.TAU_MAX)
