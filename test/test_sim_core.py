"""The ROS-free simulation core: scenes, profiles, obstacles, camera model, robot-side command handling."""
import numpy as np
import pytest

from panda_common import panda_limits
from sim_bridge.bridge_config import BridgeConfig
from sim_bridge.camera import camera_model
from panda_common.panda_model import PandaKinematics
from sim_bridge.robot_side import RobotSide
from sim_bridge.simulation import PandaSim

pytestmark = pytest.mark.unit


def _segment_distance(p, a, b):
    t = np.clip(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
    return np.linalg.norm(p - (a + t * (b - a)))


@pytest.mark.parametrize("task", ["reach", "push", "obstacle"])
def test_gravity_compensation_holds_the_arm_still_in_nominal(task):
    sim = PandaSim(task, seed=3)
    start = sim.tcp_position()
    for _ in range(2000):  # 2 s of simulated time
        sim.step(np.zeros(panda_limits.N_JOINTS))
    assert np.linalg.norm(sim.tcp_position() - start) < 1e-3


def test_same_seed_and_torques_give_identical_trajectories():
    rng = np.random.default_rng(0)
    torques = rng.normal(0.0, 2.0, (300, panda_limits.N_JOINTS))
    runs = []
    for _ in range(2):
        sim = PandaSim("obstacle", seed=11, profile="gap", n_obstacles=3)
        runs.append(np.array([(sim.step(t), sim.q)[1] for t in torques]))
    assert np.array_equal(runs[0], runs[1])


def test_gap_profile_differs_measurably_from_nominal_for_the_same_open_loop_torques():
    t = np.arange(500) * 1e-3
    torques = np.outer(np.sin(2 * np.pi * 2 * t), [3.0, 3.0, 2.0, 2.0, 0.5, 0.5, 0.3])
    final = {}
    for profile in ("nominal", "gap"):
        sim = PandaSim("reach", seed=0, profile=profile)
        for tau in torques:
            sim.step(tau)
        final[profile] = sim.tcp_position()
    # Far beyond the encoder noise (5e-5 rad, ~0.05 mm at the TCP).
    assert np.linalg.norm(final["gap"] - final["nominal"]) > 0.01


def test_gap_is_small_enough_for_a_feedback_controller_to_absorb():
    kp = np.array([600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0])
    kd = np.array([50.0, 50.0, 50.0, 20.0, 20.0, 20.0, 10.0])
    errors = {}
    for profile in ("nominal", "gap"):
        sim = PandaSim("reach", seed=0, profile=profile)
        target, start = sim.q, sim.tcp_position()
        for _ in range(1000):
            sim.step(kp * (target - sim.q) - kd * sim.qd)
        errors[profile] = np.linalg.norm(sim.tcp_position() - start)
    assert errors["nominal"] < 1e-4 and errors["gap"] < 0.01


def test_gap_reports_noisy_encoders_and_delays_commands_nominal_does_not():
    nominal, gap = PandaSim("reach", 0), PandaSim("reach", 0, profile="gap")
    assert np.array_equal(nominal.q, nominal.q_true)
    assert 0 < np.max(np.abs(gap.q - gap.q_true)) < 5e-4
    kick = np.array([5.0, 0, 0, 0, 0, 0, 0])
    nominal.step(kick)
    gap.step(kick)
    assert nominal.qd_true[0] > 1e-3  # nominal responds at once
    assert abs(gap.qd_true[0]) < 0.01 * nominal.qd_true[0]  # gap: the kick is still in flight (3 ms latency)
    for _ in range(3):
        gap.step(np.zeros(7))
    assert gap.qd_true[0] > 0.2 * nominal.qd_true[0]


def test_gap_harsh_has_the_identified_friction_span_a_heavier_payload_and_quantised_encoders():
    from panda_common.panda_model import model_frames
    from sim_bridge.profiles import GAP, GAZ_FRICTION_SPAN

    sim = PandaSim("reach", 0, profile="gap_harsh")
    dofs = [sim.model.joint(n).dofadr[0] for n in panda_limits.JOINT_NAMES]
    np.testing.assert_allclose(sim.model.dof_frictionloss[dofs], GAZ_FRICTION_SPAN)
    np.testing.assert_allclose(sim.model.dof_damping[dofs], 2.0 * np.array(GAP.damping))
    tcp = sim.model.body(model_frames("panda")[2])
    assert tcp.mass[0] == 1.0 and tcp.ipos[2] == 0.05  # the unknown payload, 5 cm past the TCP
    resolution = 2.0 * np.pi / 2 ** 16
    for _ in range(20):
        sim.step(np.zeros(7))
        steps = sim.q / resolution
        np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)  # multiples of the resolution
        assert 0 < np.max(np.abs(sim.q - sim.q_true)) < 2e-3


def test_gap_harsh_is_further_from_nominal_than_gap():
    kp = np.array([600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0])
    kd = np.array([50.0, 50.0, 50.0, 20.0, 20.0, 20.0, 10.0])
    sag = {}
    for profile in ("nominal", "gap", "gap_harsh"):
        sim = PandaSim("reach", seed=0, profile=profile)
        target, start = sim.q, sim.tcp_position()
        for _ in range(1000):  # the same joint PD on the unknown payload and friction
            sim.step(kp * (target - sim.q) - kd * sim.qd)
        sag[profile] = np.linalg.norm(sim.tcp_position() - start)
    assert sag["nominal"] < sag["gap"] < sag["gap_harsh"]


@pytest.mark.parametrize("n", [1, 3])
def test_obstacles_are_true_obstacles_resampled_on_every_reset(n):
    sim = PandaSim("obstacle", seed=0, n_obstacles=n)
    seen = []
    for seed in range(8):
        episode = sim.reset(seed)
        obstacles = sim.obstacles()
        assert len(obstacles) == n
        first = obstacles[0]
        # The straight reach from the start TCP to the goal passes through the first obstacle.
        inner = float(np.min(first["size"]))
        assert _segment_distance(first["position"], episode.extra["start_tcp"], episode.goal) < inner
        assert not sim.in_collision_with_obstacle()
        seen.append((first["kind"], tuple(np.round(first["position"], 4)), tuple(np.round(first["rgba"], 3))))
    assert len(set(seen)) == len(seen)
    assert {o["kind"] for o in PandaSim("obstacle", 0, n_obstacles=3).obstacles()} | {s[0] for s in seen} \
        == {"cuboid", "sphere", "cylinder"}


def test_driving_straight_to_the_goal_collides_with_the_obstacle():
    sim = PandaSim("obstacle", seed=3)
    kin = PandaKinematics()
    for _ in range(3000):
        jac = kin.jacobian(sim.q)[:3]
        sim.step(np.clip(jac.T @ (200.0 * (sim.goal - sim.tcp_position())) - 5.0 * sim.qd, -20, 20))
        if sim.in_collision_with_obstacle():
            break
    assert sim.in_collision_with_obstacle()


def test_camera_model_projects_the_box_onto_its_pixels():
    sim = PandaSim("push", seed=5)
    cam = camera_model(sim.model, sim.data, 128, 128)
    position, _ = sim.box_pose()
    u, v = cam.project(position)[0]
    image = sim.render(128, 128).astype(int)
    wood = (image[..., 0] > image[..., 2] + 40) & (image[..., 0] < 200)
    ys, xs = np.nonzero(wood)
    assert wood.sum() > 20
    assert abs(xs.mean() - u) < 2.0 and abs(ys.mean() - v) < 2.0
    assert np.allclose(cam.back_project_to_plane((u, v), position[2]), position, atol=1e-9)
    # OpenCV optical frame: z (optical axis) points from the camera towards the scene.
    assert np.dot(cam.rotation[:, 2], position - cam.position) > 0


def test_images_show_the_current_state_not_the_poses_before_the_last_step():
    import mujoco

    from sim_bridge.scenes import CAMERA
    sim = PandaSim("obstacle", seed=3)
    for _ in range(60):  # fast enough (4 rad/s) that 1 ms of motion shows in the image
        sim.step(np.array([30.0, -30.0, 20.0, -20.0, 5.0, 5.0, 2.0]))
    image = sim.render(128, 128).copy()
    renderer = mujoco.Renderer(sim.model, 128, 128)
    renderer.update_scene(sim.data, camera=CAMERA)
    before_step = renderer.render().copy()  # the live data's poses: those mj_step started from
    mujoco.mj_forward(sim.model, sim.data)
    renderer.update_scene(sim.data, camera=CAMERA)
    now = renderer.render().copy()
    renderer.close()
    assert np.array_equal(image, now) and not np.array_equal(image, before_step)


def test_robot_side_rejects_bad_commands_and_keeps_the_last_valid_one():
    robot = RobotSide()
    assert robot.submit([1.0] * 7, 0.0) is None
    robot.torque(0.0, np.zeros(7))
    for bad in ([np.nan] + [0.0] * 6, [np.inf] * 7, [1.0] * 6, [1.0] * 8, ["x"] * 7):
        assert robot.submit(bad, 0.001) is not None
    assert robot.commands_rejected == 5 and robot.commands_applied == 1
    tau, _ = robot.torque(0.002, np.zeros(7))
    assert np.all(np.isfinite(tau)) and np.allclose(tau, 1.0)


def test_robot_side_clamps_to_the_panda_limits_and_limits_the_rate():
    robot = RobotSide()
    outputs = []
    for k in range(200):
        robot.submit([500.0] * 7, k * 1e-3)
        outputs.append(robot.torque(k * 1e-3, np.zeros(7))[0])
    steps = np.diff(np.array([np.zeros(7)] + outputs), axis=0)
    assert np.all(np.abs(steps) <= panda_limits.TAU_RATE_MAX * 1e-3 + 1e-9)
    assert np.allclose(outputs[-1], np.minimum(200.0, panda_limits.TAU_MAX))
    assert np.all(np.abs(outputs) <= panda_limits.TAU_MAX)


def test_robot_side_without_the_rate_limit_still_clamps_and_a_new_command_restarts_the_slew():
    free = RobotSide(torque_rate_limit=False)
    free.submit([500.0, -500.0, 5.0, 0, 0, 0, 0], 0.0)
    out = free.torque(0.0, np.zeros(7))[0]
    np.testing.assert_allclose(out, np.clip([500.0, -500.0, 5.0, 0, 0, 0, 0],
                                            -panda_limits.TAU_MAX, panda_limits.TAU_MAX))
    limited = RobotSide()
    limited.submit([3.0] * 7, 0.0)
    outs = [limited.torque(k * 1e-3, np.zeros(7))[0] for k in range(5)]
    np.testing.assert_allclose(outs[2], 3.0)  # settled on the target after 3 steps of 1 N m
    limited.submit([-2.0] * 7, 5e-3)  # a new command after settling is rate limited again
    np.testing.assert_allclose(limited.torque(5e-3, np.zeros(7))[0], 2.0)


def test_watchdog_brakes_by_damping_and_releases_when_commands_return():
    robot = RobotSide(watchdog_period=0.02)
    robot.submit([0.0] * 7, 0.0)
    _, events = robot.torque(0.0, np.zeros(7))
    assert not robot.braking
    qd = np.full(7, 0.5)
    _, events = robot.torque(0.015, qd)
    assert not robot.braking and not events
    tau, events = robot.torque(0.025, qd)
    assert robot.braking and [e.event for e in events] == ["watchdog_brake"] and robot.watchdog_trips == 1
    assert np.all(tau < 0)  # opposes the motion
    robot.submit([0.0] * 7, 0.026)
    _, events = robot.torque(0.026, qd)
    assert not robot.braking and [e.event for e in events] == ["watchdog_release"]


def test_watchdog_braking_stops_a_moving_arm_in_simulation():
    sim, robot = PandaSim("reach", 0), RobotSide()
    robot.submit([10.0, 0, 0, 0, 0, 0, 0], 0.0)
    for _ in range(20):
        sim.step(robot.torque(sim.time, sim.qd)[0])
    moving = abs(sim.qd[0])
    for _ in range(300):  # commands stopped
        sim.step(robot.torque(sim.time, sim.qd)[0])
    assert robot.braking and moving > 0.05 and abs(sim.qd[0]) < 0.01 * moving


def test_joint_limit_hits_are_reported_once_per_approach():
    robot = RobotSide()
    q = np.array(panda_limits.Q_NEUTRAL)
    assert robot.check_joint_limits(q) == []
    q[3] = panda_limits.Q_MAX[3]
    events = robot.check_joint_limits(q)
    assert [e.event for e in events] == ["joint_limit"] and "panda_joint4" in events[0].detail
    assert robot.check_joint_limits(q) == [] and robot.joint_limit_hits == 1


def test_bad_parameters_are_reported_by_name():
    with pytest.raises(ValueError) as err:
        BridgeConfig(task="fly", mode="slow", image_width=4, watchdog_period=0.0).validate()
    for word in ("task", "mode", "image_width", "watchdog_period"):
        assert word in str(err.value)
    assert BridgeConfig(task="obstacle", n_obstacles=3).validate().n_obstacles == 3


def test_the_bridge_core_reports_each_obstacle_contact_once_as_it_begins():
    from sim_bridge.bridge_core import BridgeCore

    core = BridgeCore("obstacle", seed=3, torque_rate_limit=False)
    kin = PandaKinematics()

    def drive() -> tuple[bool, list]:
        """The straight drive to the goal of the test above, through the robot side."""
        sim = core.sim
        touching_before = sim.in_collision_with_obstacle()
        core.submit(np.clip(kin.jacobian(sim.q)[:3].T @ (200.0 * (sim.goal - sim.tcp_position()))
                            - 5.0 * sim.qd, -20, 20))
        return touching_before, [e for e in core.step() if e.event == "obstacle_collision"]

    steps = 0
    while steps < 3000 and not drive()[1]:
        steps += 1
    assert steps < 3000 and core.counters.obstacle_collisions == 1
    assert core.sim.in_collision_with_obstacle()
    # Pressing on: an event again only where a contact begins anew, never while one lasts.
    repeats = [touching for touching, events in (drive() for _ in range(100)) if events]
    assert not any(repeats) and core.counters.obstacle_collisions == 1 + len(repeats)
