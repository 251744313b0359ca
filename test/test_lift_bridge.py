"""The multi-arm lifting scene behind the sim bridge (sim_bridge.lift_scene, lift_sim), the per-arm topic names
and the dual_lift_clas graph profile's parameters."""
from __future__ import annotations

import numpy as np
import pytest

from clas.envs import MultiPandaLiftEnv
from panda_bringup.graph_profiles import default_params_file, load_params, profile_by_name, run_params, write_params
from panda_common import topics
from sim_bridge.lift_scene import compile_lift
from sim_bridge.lift_sim import LiftBridgeCore, LiftSim

pytestmark = pytest.mark.unit


@pytest.mark.parametrize("seed", [0, 5])
def test_the_bridge_scene_starts_where_the_training_environment_starts(seed):
    env = MultiPandaLiftEnv(physics_dt=0.001)
    env.reset(seed=seed)
    sim = LiftSim(seed=seed)
    np.testing.assert_array_equal(sim.data.qpos, env.data.qpos)
    np.testing.assert_array_equal(sim.model.eq_data, env.model.eq_data)  # the welds where the hands are
    np.testing.assert_array_equal(sim.data.xpos, env.data.xpos)
    assert sim.model.opt.timestep == env.model.opt.timestep == 0.001


def test_the_torque_scene_is_the_velocity_scene_without_its_actuators():
    velocity, torque = compile_lift("dual-arm-lift"), compile_lift("dual-arm-lift", actuation="torque")
    assert (velocity.nu, torque.nu) == (14, 0)
    for field in ("body_mass", "body_gravcomp", "geom_size", "jnt_range", "dof_armature", "eq_data"):
        np.testing.assert_array_equal(getattr(velocity, field), getattr(torque, field), err_msg=field)
    with pytest.raises(ValueError, match="unknown actuation"):
        compile_lift("dual-arm-lift", actuation="position")


def test_lockstep_steps_once_every_arm_has_answered_and_a_rejected_command_is_an_answer():
    core = LiftBridgeCore(seed=0)
    assert not core.all_submitted
    assert core.submit(0, np.zeros(7)) is None
    assert core.answered(0) and not core.all_submitted
    assert "non-finite" in core.submit(1, [np.nan] * 7)
    assert core.all_submitted  # arm 1 answered: its last valid command (none yet: braked) is held
    core.step()
    assert core.steps == 1 and not core.answered(0) and not core.answered(1)
    assert core.robots[1].commands_rejected == 1 and core.robots[0].commands_applied == 1
    with pytest.raises(ValueError, match=r"arm must be in \[0, 2\)"):
        core.submit(2, np.zeros(7))


def test_each_arm_moves_by_its_own_torque_only():
    core = LiftBridgeCore(seed=1)
    q0 = [core.sim.q(i) for i in range(2)]
    tau = np.zeros(7)
    tau[0] = 10.0
    for _ in range(50):
        core.submit(0, tau)
        core.submit(1, np.zeros(7))
        core.step()
    moved = [np.abs(core.sim.q(i) - q0[i])[0] for i in range(2)]
    assert moved[0] > 1e-3  # joint 1 of arm 0 turned
    assert core.sim.pot_height() < 0.05 and np.isfinite(core.sim.pot_pose()[0]).all()


def test_per_arm_topics_are_the_single_arm_ones_under_the_arm_namespace():
    assert topics.in_namespace(topics.JOINT_STATES, topics.arm_namespace(1)).name == "/arm_1/joint_states"
    assert topics.in_namespace(topics.TORQUE_COMMAND, "/arm_0").name == "/arm_0/panda/torque_command"
    assert topics.in_namespace(topics.POLICY_ACTION, "arm_0").qos == topics.POLICY_ACTION.qos
    assert topics.in_namespace(topics.JOINT_STATES, "") is topics.JOINT_STATES  # the single-arm graph
    for bad in ("0arm", "arm-0", "arm 0"):
        with pytest.raises(ValueError, match="namespace"):
            topics.in_namespace(topics.JOINT_STATES, bad)


def test_the_dual_lift_profile_puts_each_arms_controller_and_agent_under_its_namespace(tmp_path):
    profile = profile_by_name("dual_lift_clas")
    params = run_params(profile, load_params(default_params_file(profile.name)), seed=4)
    assert params["lift_bridge"]["seed"] == 4
    for i in range(2):
        controller, agent = params[f"controller_{i}"], params[f"clas_agent_{i}"]
        assert controller["arm_namespace"] == agent["arm_namespace"] == f"arm_{i}" and agent["agent"] == i
        assert (controller["action_space"], controller["policy_rate"], controller["safety_layer"]) == ("JV", 20.0, True)
        assert "use_sim_time" not in agent  # an agent acts on its joint states' stamps: no /clock subscription
    assert [profile.executable_of(n) for n in params] == ["lift_bridge", "controller", "controller", "clas_agent",
                                                          "clas_agent"]
    assert "&" not in write_params(params, tmp_path / "params.yaml").read_text()  # rcl refuses YAML aliases


def test_the_dual_lift_profile_refuses_what_the_policy_cannot_run():
    profile = profile_by_name("dual_lift_clas")
    base = load_params(default_params_file(profile.name))
    with pytest.raises(ValueError, match="lockstep only"):
        run_params(profile, base, mode="realtime")
    wrong = {**base, "controller_1": {"arm_namespace": "arm_0"}}
    with pytest.raises(ValueError, match="controller_1 must run under arm_1"):
        run_params(profile, wrong)
    slow = {**base, "controller_0": {**base["controller_0"], "policy_rate": 60.0}}
    with pytest.raises(ValueError, match="policy_rate"):
        run_params(profile, slow)
    # The safety layer alone may be turned off (clas_lift_graph --no-safety-layer), per controller.
    bare = {**base, "controller_0": {**base["controller_0"], "safety_layer": False}}
    params = run_params(profile, bare)
    assert params["controller_0"]["safety_layer"] is False and params["controller_1"]["safety_layer"] is True
