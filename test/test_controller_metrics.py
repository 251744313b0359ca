"""ECV (Eq. 6.5) and NTE (Eq. 6.6) against hand-computed values on scripted trajectories."""
from __future__ import annotations

import numpy as np
import pytest

from controller_node.spaces import make_controller
from panda_common import panda_limits

pytestmark = pytest.mark.unit

DT = 1 / 60
Q0 = panda_limits.Q_NEUTRAL.copy()
ZERO = np.zeros(7)


def jv_action(joint1: float) -> np.ndarray:
    a = np.zeros(7)
    a[0] = joint1
    return a


def test_jv_ecv_flags_and_nte_match_hand_computation():
    # Joint 1 limits: 2.175 rad/s, 15 rad/s^2, 7500 rad/s^3; JV at velocity_scale 1 scales a by 2.175 rad/s.
    ctrl = make_controller("JV", DT, velocity_scale=1.0)
    ctrl.reset(Q0, ZERO)
    # (action on joint 1, measured joint-1 velocity at the start of the step)
    script = [(0.1, 0.0), (0.2, 0.2), (0.35, 0.4), (-1.0, 0.7), (-1.0, -2.0)]
    # targets 0.2175, 0.435, 0.76125, -2.175, -2.175 rad/s
    # acc 13.05, 13.05, 19.575 (>15), -176.175 (>15), 0
    # jerk 783, 0, 391.5, -11745 (>7500), 10570.5 (>7500)
    expected = [(False, False, False), (False, False, False), (False, True, False),
                (False, True, True), (False, False, True)]
    flags = []
    for a, measured in script:
        qd = ZERO.copy()
        qd[0] = measured
        ctrl.set_action(jv_action(a), Q0, qd)
        m = ctrl.step_metrics()
        flags.append((m.velocity_violation, m.acceleration_violation, m.jerk_violation))
        assert m.ecv == any(flags[-1])
    assert flags == expected
    # NTE of step 4 (target -2.175) against the velocity measured at step 5 (-2.0):
    # only joint 1 differs; range 2 * 2.175; mean over 7 joints.
    assert ctrl.step_metrics().nte == pytest.approx(0.175 / 4.35 / 7)
    ntes = [abs(t - m) / 4.35 / 7 for t, m in zip([0.2175, 0.435, 0.76125, -2.175], [0.2, 0.4, 0.7, -2.0])]
    episode = ctrl.episode_metrics()
    assert episode.steps == 5
    assert episode.ecv == pytest.approx(3 / 5)
    assert episode.nte == pytest.approx(np.mean(ntes))


def test_jp_velocity_violation_and_position_nte():
    ctrl = make_controller("JP", DT)
    ctrl.reset(Q0, ZERO)
    span = panda_limits.Q_MAX - panda_limits.Q_MIN
    goal = Q0.copy()
    goal[2] += 0.1  # 0.1 rad in one 1/60 s step: 6 rad/s > 2.175 rad/s
    n = panda_limits.Q_NEUTRAL  # JP: a = 0 is Q_NEUTRAL, +-1 the limits
    a = np.where(goal >= n, (goal - n) / (panda_limits.Q_MAX - n), (goal - n) / (n - panda_limits.Q_MIN))
    ctrl.set_action(a, Q0, ZERO)
    m = ctrl.step_metrics()
    # JP's velocity target is clipped to the limit (controller_node.action_spaces), so the jump shows as an
    # acceleration and jerk violation, not a velocity one.
    assert m.ecv and not m.velocity_violation and m.acceleration_violation and m.jerk_violation
    assert np.isnan(m.nte)  # no completed step yet
    reached = Q0.copy()
    reached[2] += 0.04
    ctrl.set_action(a, reached, ZERO)
    assert ctrl.step_metrics().nte == pytest.approx(0.06 / span[2] / 7)
    # The target did not move: zero velocity, but the braking from 6 rad/s is an acceleration violation.
    m = ctrl.step_metrics()
    assert not m.velocity_violation and m.acceleration_violation


def test_cv_nte_uses_the_tcp_velocity_and_the_speed_range():
    ctrl = make_controller("CV", DT)
    ctrl.reset(Q0, ZERO)
    ctrl.set_action([0.2, 0.0, 0.0], Q0, ZERO)  # 0.1 m/s along x
    ctrl.set_action([0.2, 0.0, 0.0], Q0, ZERO)  # measured at rest: error 0.1 m/s on x
    assert ctrl.step_metrics().nte == pytest.approx(0.1 / 1.0 / 3)


def test_jt_nte_is_undefined_and_ecv_uses_the_measured_velocity():
    ctrl = make_controller("JT", DT)
    ctrl.reset(Q0, ZERO)
    fast = ZERO.copy()
    fast[5] = 3.0  # beyond 2.61 rad/s
    ctrl.set_action(ZERO, Q0, ZERO)
    ctrl.set_action(ZERO, Q0, fast)
    m = ctrl.step_metrics()
    assert m.velocity_violation and np.isnan(m.nte)
