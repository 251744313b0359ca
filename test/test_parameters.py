"""The parameter schemas (panda_common.parameters): the schema logic, the generated files, and the
nodes refusing unknown, mistyped and out-of-range parameters with one line and exit code 2."""
from __future__ import annotations

import dataclasses
import subprocess
import sys
import time

import pytest

from panda_common.parameters import SCHEMAS, Entry, ParameterError, Schema, generated_files, \
    node_section, read_params_file, schema_for
from ros_processes import ROOT, executable, process, wait_until


def _schema() -> Schema:
    return Schema("demo", [
        Entry("rate", "double", 60.0, "Hz", validation={"gt<>": [0.0], "lt_eq<>": [1000.0]}),
        Entry("mode", "string", "a", "mode", validation={"one_of<>": [["a", "b"]]}),
        Entry("gains", "double_array", [1.0, 2.0], "gains", validation={"lower_element_bounds<>": [0.0]}),
        Entry("count", "int", 1, "count", validation={"bounds<>": [1, 3]}),
        Entry("box", "double_array", [0.0] * 4, "box", read_only=False, validation={"fixed_size<>": [4]}),
    ])


@pytest.mark.unit
def test_the_schema_types_checks_and_reports_every_error_on_one_line():
    schema = _schema()
    config = schema.config({"rate": 100, "gains": [3, 4]})
    assert dataclasses.is_dataclass(config) and config.rate == 100.0 and isinstance(config.rate, float)
    assert config.gains == (3.0, 4.0) and config.mode == "a" and config.count == 1
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.rate = 1.0
    with pytest.raises(ParameterError) as err:
        schema.config({"rate": 0.0, "mode": "c", "gains": [-1.0], "count": 4, "box": [1.0]})
    text = str(err.value)
    assert "\n" not in text
    for part in ("rate must be > 0.0, <= 1000.0", "mode must be one of ('a', 'b')", "gains must be each >= 0.0",
                 "count must be in [1, 3]", "box needs 4 values"):
        assert part in text, text
    for bad in ({"rate": "fast"}, {"rate": True}, {"count": 1.0}, {"mode": 3}, {"gains": "1.0"}):
        with pytest.raises(ParameterError, match="must be"):
            schema.config(bad)
    with pytest.raises(ParameterError, match=r"unknown parameter 'rte' \(known: rate, mode, gains, count, box\)"):
        schema.config({"rte": 1.0})


@pytest.mark.unit
def test_every_node_schema_loads_and_its_generated_files_are_up_to_date():
    for node in SCHEMAS:
        schema = schema_for(node)
        assert schema.node == node and schema.entries
        assert all(e.description for e in schema.entries)
        assert schema.config({}) == schema.config_class()  # the defaults pass their own checks
    stale = [str(path.relative_to(ROOT)) for path, text in generated_files().items()
             if not path.is_file() or path.read_text() != text]
    assert not stale, f"out of date: {stale}; run python -m panda_common.parameters --write"
    result = subprocess.run([sys.executable, "-m", "panda_common.parameters", "--check"], cwd=ROOT,
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr


@pytest.mark.unit
def test_a_generated_params_file_reads_back_as_the_defaults(tmp_path):
    for node, (_, config) in SCHEMAS.items():
        sections = read_params_file(ROOT / config)
        assert schema_for(node).config(sections[node]) == schema_for(node).config_class(), node


@pytest.mark.unit
def test_a_wildcard_section_applies_to_every_node(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text("/**:\n  ros__parameters:\n    use_sim_time: true\n    seed: 3\n"
                    "sim_bridge:\n  ros__parameters:\n    seed: 4\n")
    sections = read_params_file(path)
    assert node_section(sections, "sim_bridge") == {"use_sim_time": True, "seed": 4}
    assert node_section(sections, "controller") == {"use_sim_time": True, "seed": 3}


@pytest.mark.unit
def test_the_graph_merge_keeps_wildcard_sections_and_refuses_unknown_keys(tmp_path):
    from panda_bringup.graph_profiles import load_params, profile_by_name, run_params

    path = tmp_path / "graph.yaml"
    path.write_text((ROOT / "panda_bringup/config/graph_reach.yaml").read_text()
                    + "/**:\n  ros__parameters:\n    use_sim_time: true\n")
    params = run_params(profile_by_name("reach"), load_params(path))
    assert all(params[node]["use_sim_time"] for node in ("sim_bridge", "controller", "policy"))
    path.write_text((ROOT / "panda_bringup/config/graph_reach.yaml").read_text().replace(
        "safety_layer: true", "safty_layer: true"))
    with pytest.raises(ValueError, match="unknown parameter 'safty_layer'"):
        run_params(profile_by_name("reach"), load_params(path))


@pytest.mark.unit
def test_node_configs_and_schemas_agree():
    """Where a ROS-free module keeps its own list or default, the schema must match it."""
    from controller_node.config import ControllerConfig
    from controller_node.loop import MODES, LoopSettings
    from controller_node.spaces import CONTROLLER_SPACES
    from bags.durable_writer import STORAGES
    from bags.recorder_config import DEFAULT_TOPICS
    from panda_common import topics
    from policy_node.runtime import OBJECT_SOURCES
    from sim_bridge.bridge_core import MODES as SIM_MODES
    from sim_bridge.bridge_config import BridgeConfig
    from sim_bridge.obstacles import KINDS, LAYOUTS, MAX_OBSTACLES
    from sim_bridge.profiles import PROFILES
    from sim_bridge.robot_side import DEFAULT_BRAKE_DAMPING, DEFAULT_WATCHDOG_PERIOD
    from sim_bridge.scenes import TASKS
    from thor_tracker_node.thor import LOWER_BOUND_TYPES
    from thor_tracker_node.tracking import BASE_TRACKERS, TrackerSettings, box_half_height

    controller = schema_for("controller").by_name
    assert controller["action_space"].choices == CONTROLLER_SPACES
    assert set(controller["mode"].choices) == set(MODES)
    loop = LoopSettings()
    for name in ("policy_rate", "control_rate", "mode", "action_timeout", "joint_state_timeout", "action_space"):
        assert getattr(loop, name) == controller[name].default, name
    config = ControllerConfig()
    for name in ("velocity_scale", "max_linear_speed", "lowpass_cutoff", "rmp_rate", "rmp_limit_barrier"):
        assert getattr(config, name) == controller[name].default
    assert config.safety == controller["safety_layer"].default
    sim = schema_for("sim_bridge").by_name
    assert sim["task"].choices == TASKS and set(sim["mode"].choices) == set(SIM_MODES)
    assert sim["profile"].choices == tuple(PROFILES)
    assert sim["n_obstacles"].validation["bounds<>"][1] == MAX_OBSTACLES
    assert sim["obstacle_layout"].choices == LAYOUTS
    assert set(sim["obstacle_shapes"].choices) == set(KINDS) and set(sim["obstacle_shapes"].default) == set(KINDS)
    assert BridgeConfig(obstacle_shapes=("sphere", "cylinder")).validate().obstacle_shapes == ("sphere", "cylinder")
    for bad in ((), ("cone",)):
        with pytest.raises(ValueError, match="obstacle_shapes"):
            BridgeConfig(obstacle_shapes=bad).validate()
    assert sim["brake_damping"].default == DEFAULT_BRAKE_DAMPING
    assert sim["watchdog_period"].default == DEFAULT_WATCHDOG_PERIOD
    assert schema_for("policy").by_name["object_source"].choices == OBJECT_SOURCES
    assert schema_for("bag_recorder").by_name["storage"].choices == tuple(STORAGES)
    assert DEFAULT_TOPICS == tuple(t.name for t in (
        topics.JOINT_STATES, topics.POLICY_ACTION, topics.CONTROLLER_STATE, topics.TORQUE_COMMAND, topics.GOAL,
        topics.EPISODE_EVENTS, topics.BRIDGE_STATUS, topics.GT_EE_POSE, topics.GT_OBJECT_POSE, topics.CLOCK_TOPIC,
        topics.OBJECT_POSITION))
    thor = schema_for("thor_tracker")
    assert thor.by_name["base_tracker"].choices == BASE_TRACKERS
    assert thor.by_name["lower_bound_type"].choices == tuple(LOWER_BOUND_TYPES)
    assert thor.by_name["plane_height"].default == pytest.approx(box_half_height())
    defaults = thor.defaults()
    defaults.pop("initial_box")
    assert dataclasses.asdict(TrackerSettings()) == defaults


# --- on a real rclpy node ---------------------------------------------------------------
@pytest.fixture
def rclpy_context():
    import rclpy
    from rclpy.context import Context
    context = Context()
    rclpy.init(context=context, args=["test", "--ros-args", "-p", "rate:=100", "-p", "box:=[1, 2, 3, 4]"])
    yield context
    rclpy.try_shutdown(context=context)


@pytest.mark.unit
def test_declared_parameters_carry_their_descriptors_and_refuse_what_the_schema_refuses(rclpy_context):
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    node = Node("demo", context=rclpy_context)
    applied = []
    try:
        config = _schema().declare(node, appliers={"box": applied.append})
        assert config.rate == 100.0 and config.box == (1.0, 2.0, 3.0, 4.0)  # ints where doubles are due
        rate = node.describe_parameter("rate")
        assert rate.read_only and rate.description == "Hz" and rate.additional_constraints == "> 0.0, <= 1000.0"
        assert (rate.floating_point_range[0].from_value, rate.floating_point_range[0].to_value) == (0.0, 1000.0)
        assert node.describe_parameter("count").integer_range[0].to_value == 3
        assert "one of a, b" in node.describe_parameter("mode").additional_constraints
        result, = node.set_parameters([Parameter("rate", value=50.0)])
        assert not result.successful and "read-only" in result.reason
        assert node.get_parameter("rate").value == 100.0
        result, = node.set_parameters([Parameter("box", value=[5, 6, 7, 8])])
        assert result.successful and applied == [(5.0, 6.0, 7.0, 8.0)]
        result, = node.set_parameters([Parameter("box", value=[1.0])])
        assert not result.successful and "box needs 4 values" in result.reason and len(applied) == 1
    finally:
        node.destroy_node()


@pytest.mark.unit
def test_an_unknown_override_is_refused_before_anything_is_declared(tmp_path):
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node

    params = tmp_path / "p.yaml"
    params.write_text("demo:\n  ros__parameters:\n    rte: 1.0\n")
    context = Context()
    rclpy.init(context=context, args=["test", "--ros-args", "--params-file", str(params)])
    node = Node("demo", context=context)
    try:
        with pytest.raises(ParameterError, match=r"^unknown parameter 'rte' \(known: rate, "):
            _schema().declare(node, appliers={"box": print})
        assert not node.has_parameter("rate")
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


# --- the node processes -------------------------------------------------------------------
def _refusal(name: str, *ros_args: str) -> str:
    result = subprocess.run([str(executable(name)), "--ros-args", *ros_args], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 2, (result.returncode, result.stderr)
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith(f"{name}: configuration error: "), result.stderr
    assert "Traceback" not in result.stdout + result.stderr
    return lines[0]


@pytest.mark.component
@pytest.mark.parametrize("node, key", [("controller", "safety_layer"), ("sim_bridge", "seed"),
                                       ("bag_recorder", "storage"), ("policy", "rate_hz")])
def test_a_misspelt_key_is_refused_in_a_params_file_and_via_p(install_dir, tmp_path, node, key):
    misspelt = key[:2] + key[3:]
    params = tmp_path / "params.yaml"
    params.write_text(f"{node}:\n  ros__parameters:\n    {misspelt}: 1\n")
    assert f"unknown parameter '{misspelt}' (known: " in _refusal(node, "--params-file", str(params))
    assert f"unknown parameter '{misspelt}' (known: " in _refusal(node, "-p", f"{misspelt}:=1")


@pytest.mark.component
@pytest.mark.parametrize("node, param, message", [
    ("controller", "control_rate:=fast", "control_rate must be a number, got 'fast'"),
    ("controller", "state_publish_divider:=0", "state_publish_divider must be >= 1, got 0"),
    ("policy", "rate_hz:=[60.0]", "rate_hz must be a number"),
    ("sim_bridge", "image_width:=2000", "image_width must be in [16, 640], got 2000"),
    ("bag_replay", "rate:=true", "rate must be a number, got True"),
])
def test_a_type_or_range_error_is_one_line_and_exit_2(install_dir, node, param, message):
    assert message in _refusal(node, "-p", param)


@pytest.mark.component
def test_an_integer_for_a_double_starts_the_policy(install_dir, tmp_path):
    log = tmp_path / "policy.log"
    with process([executable("policy"), "--ros-args", "-p", "rate_hz:=60"], log) as proc:
        assert wait_until(lambda: "publishing /policy/action at 60 Hz" in log.read_text()
                          or proc.poll() is not None, 60), log.read_text()
        time.sleep(0.5)
        assert proc.poll() is None, log.read_text()


@pytest.mark.component
def test_setting_a_read_only_parameter_of_the_running_controller_is_refused(install_dir, tmp_path):
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    log = tmp_path / "controller.log"
    context = Context()
    rclpy.init(context=context)
    node = Node("param_probe", context=context)
    from rclpy.executors import SingleThreadedExecutor
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        with process([executable("controller"), "--ros-args", "-p", "mode:=realtime"], log) as proc:
            client = AsyncParameterClient(node, "controller")
            assert client.wait_for_services(timeout_sec=60.0), log.read_text()
            future = client.set_parameters([Parameter("safety_layer", value=True)])
            executor.spin_until_future_complete(future, timeout_sec=30.0)
            result, = future.result().results
            assert not result.successful and "read-only" in result.reason
            future = client.get_parameters(["safety_layer"])
            executor.spin_until_future_complete(future, timeout_sec=30.0)
            assert future.result().values[0].bool_value is False
            assert proc.poll() is None, log.read_text()
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
