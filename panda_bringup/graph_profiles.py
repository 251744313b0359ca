"""Graph profiles: which executables make up a graph, and the run-time parameters they need.

A profile's static parameters live in ``panda_bringup/config/graph_<profile>.yaml``
(a standard ROS 2 params file, one section per node name). What depends on
the run (the seed, the robot profile, the tracker's first box, where the bag
goes) is applied here and written into one merged params file per run, so
every node of a run reads exactly one file and the file is kept with its logs.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from panda_common.parameters import WILDCARD, node_section, schema_for
from panda_common.paths import data_path

CONFIG_DIR = data_path("panda_bringup", "config")


@dataclass(frozen=True)
class Profile:
    name: str
    nodes: tuple[str, ...]  # node names; each is also its executable's name
    task: str
    description: str
    bridge: str = "sim_bridge"  # the robot's node: sim_bridge, franka_bridge (a real arm, wall time) or lift_bridge
    executables: tuple[str, ...] = ()  # per node its executable where it is not the node's name (several arms)

    def executable_of(self, node: str) -> str:
        """The executable that runs ``node`` (a recorder, not among the profile's nodes, runs itself)."""
        if self.executables and node in self.nodes:
            return self.executables[self.nodes.index(node)]
        return node


PROFILES: dict[str, Profile] = {
    "reach": Profile("reach", ("sim_bridge", "controller", "policy"), "reach",
                     "reach a goal with the shipped JV policy; lockstep sim time"),
    "push": Profile("push", ("sim_bridge", "controller", "policy", "thor_tracker"), "push",
                    "push the box to the goal; the policy gets the box position from THOR"),
    "obstacle": Profile("obstacle", ("sim_bridge", "controller", "vae_encoder", "policy"), "obstacle",
                        "reach past obstacles: camera -> beta-VAE latent -> TD3 policy -> RMP controller"),
    "reach_franky": Profile("reach_franky", ("franka_bridge", "controller", "policy"), "reach",
                            "reach on an FR3 through libfranka (franka_bridge; tested on franky-sim only) with "
                            "the FR3 JV policy; wall time, the goal drawn by the policy", bridge="franka_bridge"),
    "dual_lift_clas": Profile("dual_lift_clas", ("lift_bridge", "controller_0", "controller_1", "clas_agent_0",
                                                 "clas_agent_1"), "dual-arm-lift",
                              "two Pandas lift the pot with the CLAS policy, decentralised: one bridge hosting both "
                              "arms, a JV controller and a CLAS agent per arm under /arm_<i>; lockstep sim time",
                              bridge="lift_bridge", executables=("lift_bridge", "controller", "controller",
                                                                 "clas_agent", "clas_agent")),
}

RECORDER = "bag_recorder"
SIM_PROFILES = ("nominal", "gap", "gap_harsh")


def default_params_file(profile: str) -> Path:
    return CONFIG_DIR / f"graph_{profile}.yaml"


def profile_by_name(name: str) -> Profile:
    if name not in PROFILES:
        raise ValueError(f"unknown profile {name!r}; choose one of {sorted(PROFILES)}")
    return PROFILES[name]


def load_params(path: Path) -> dict[str, Any]:
    """A ROS 2 params file as {node: {param: value}} (rclpy's reader, panda_common.parameters);
    a ``/**`` section is kept under that key and applies to every node of a run. ValueError
    naming what is wrong."""
    from panda_common.parameters import read_params_file

    return read_params_file(Path(path))


MODES = ("lockstep", "realtime")


def tracker_initial_box(seed: int, sim_profile: str, width: int, height: int) -> list[float]:
    """The box a detector would hand THOR in the first image of the push episode `seed`."""
    from sim_bridge.simulation import PandaSim
    from thor_tracker_node.tracking import initial_box_from_sim
    sim = PandaSim("push", seed=seed, profile=sim_profile)
    return [float(v) for v in initial_box_from_sim(sim, width, height)]


def run_params(profile: Profile, base: dict[str, Any], seed: int | None = None,
               sim_profile: str | None = None, bag: Path | None = None,
               without: tuple[str, ...] = (), mode: str | None = None) -> dict[str, Any]:
    """The merged parameters of one run: the profile's file plus what this run decides.

    ``without`` leaves nodes out (e.g. the policy, to exercise the rest of the graph alone).
    ``mode`` (``lockstep`` or ``realtime``) sets the sim bridge's and the controller's mode.
    A ``franka_bridge`` profile: :func:`franka_run_params`.
    """
    if profile.bridge == "franka_bridge":
        return franka_run_params(profile, base, seed, sim_profile, bag, without, mode)
    if profile.bridge == "lift_bridge":
        return lift_run_params(profile, base, seed, sim_profile, bag, without, mode)
    unknown = [n for n in without if n not in profile.nodes]
    if unknown or "sim_bridge" in without:
        raise ValueError(f"cannot leave out {unknown or ['sim_bridge']} of profile {profile.name}")
    missing = [n for n in profile.nodes if n not in base and WILDCARD not in base]
    if missing:
        raise ValueError(f"profile {profile.name}: the params file has no section for {missing}")
    params = {node: node_section(base, node) for node in {*profile.nodes, RECORDER, *base} - {WILDCARD}}
    sim = params["sim_bridge"]
    if sim.get("task", profile.task) != profile.task:
        raise ValueError(f"profile {profile.name} needs sim_bridge task {profile.task}, got {sim['task']}")
    sim["task"] = profile.task
    if mode is not None:
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        sim["mode"] = mode
        params.setdefault("controller", {})["mode"] = mode
    modes = (_value(params, "sim_bridge", "mode"), _value(params, "controller", "mode"))
    if modes[0] != modes[1]:
        # A lockstep sim waits for each command; a realtime one steps on wall time and counts
        # every step without a fresh command as stale.
        raise ValueError(f"sim_bridge and controller must run the same mode, got {modes[0]} and {modes[1]}")
    if seed is not None:
        sim["seed"] = int(seed)
    if sim_profile is not None:
        if sim_profile not in SIM_PROFILES:
            raise ValueError(f"sim profile must be one of {SIM_PROFILES}, got {sim_profile!r}")
        sim["profile"] = sim_profile
    if "policy" not in without and "controller" not in without and \
            params["policy"].get("action_space") != params["controller"].get("action_space"):
        raise ValueError("policy and controller must run the same action_space")
    nodes = [n for n in profile.nodes if n not in without]
    tracked = profile.task == "push" and "thor_tracker" in nodes and params["policy"].get("object_source") == "tracker"
    if "policy" in nodes and (profile.task == "obstacle" or tracked):
        apply_policy_camera_rate(params["policy"], _value(params, "sim_bridge", "camera_rate"))
    if "policy" in nodes and "controller" in nodes and profile.task == "obstacle":
        apply_obstacle_policy_requirements(params, nodes)
    elif "policy" in nodes and "controller" in nodes:
        apply_policy_controller_config(params["policy"], params["controller"], profile.task)
    if "thor_tracker" in nodes:
        tracker = params["thor_tracker"]
        if not any(tracker.get("initial_box", [0.0] * 4)):
            tracker["initial_box"] = tracker_initial_box(
                *(_value(params, "sim_bridge", key) for key in ("seed", "profile", "image_width", "image_height")))
    if bag is not None:
        params[RECORDER]["output"] = str(bag)
        nodes.append(RECORDER)
    for node in nodes:
        # Every node of a lockstep graph runs on the simulator's /clock; the recorder
        # keeps wall receive times so that its 1 s flush is a wall-clock second.
        if node not in ("sim_bridge", RECORDER):
            params[node]["use_sim_time"] = True
    for node in nodes:
        # Refused here, before any process starts, as the node itself would refuse it.
        schema_for(node).config({k: v for k, v in params[node].items() if k != "use_sim_time"})
    return {node: params[node] for node in nodes}


def franka_run_params(profile: Profile, base: dict[str, Any], seed: int | None = None,
                      sim_profile: str | None = None, bag: Path | None = None,
                      without: tuple[str, ...] = (), mode: str | None = None) -> dict[str, Any]:
    """The merged parameters of a run on a real arm (``franka_bridge``): every node on wall time (the
    robot publishes no /clock), the controller in realtime mode, one robot model for the bridge, the
    controller and the policy, and ``seed`` as the episode whose goal the policy draws (goal_seed)."""
    bridge = profile.bridge
    unknown = [n for n in without if n not in profile.nodes]
    if unknown or bridge in without:
        raise ValueError(f"cannot leave out {unknown or [bridge]} of profile {profile.name}")
    if sim_profile is not None:
        raise ValueError(f"profile {profile.name} drives a real arm: a sim profile ({sim_profile}) does not apply")
    if mode not in (None, "realtime"):
        raise ValueError(f"profile {profile.name} runs on the robot's clock: mode realtime only, got {mode!r}")
    missing = [n for n in profile.nodes if n not in base and WILDCARD not in base]
    if missing:
        raise ValueError(f"profile {profile.name}: the params file has no section for {missing}")
    params = {node: node_section(base, node) for node in {*profile.nodes, RECORDER, *base} - {WILDCARD}}
    nodes = [n for n in profile.nodes if n not in without]
    if "controller" in nodes:
        if params["controller"].get("mode", "realtime") != "realtime":
            raise ValueError(f"profile {profile.name}: the controller must run in realtime mode, "
                             f"got {params['controller']['mode']}")
        params["controller"]["mode"] = "realtime"
    models = {n: _value(params, n, "robot_model") for n in (bridge, "controller", "policy") if n in nodes}
    if len(set(models.values())) > 1:
        raise ValueError(f"profile {profile.name}: one robot model for every node, got {models}")
    if "policy" in nodes and seed is not None:
        params["policy"]["goal_seed"] = int(seed)
    if "policy" in nodes and "controller" in nodes:
        if params["policy"].get("action_space") != params["controller"].get("action_space"):
            raise ValueError("policy and controller must run the same action_space")
        apply_policy_controller_config(params["policy"], params["controller"], profile.task)
    if bag is not None:
        params[RECORDER]["output"] = str(bag)
        nodes.append(RECORDER)
    for node in nodes:
        schema_for(node).config({k: v for k, v in params[node].items() if k != "use_sim_time"})
    return {node: params[node] for node in nodes}


def lift_run_params(profile: Profile, base: dict[str, Any], seed: int | None = None,
                    sim_profile: str | None = None, bag: Path | None = None,
                    without: tuple[str, ...] = (), mode: str | None = None) -> dict[str, Any]:
    """The merged parameters of a multi-arm lifting run (``lift_bridge``): arm i's controller and agent under
    the namespace ``arm_<i>``, agent i as agent i of the export, every controller in the space and at the rate
    the CLAS policy acts in (JV at 20 Hz, clas.decentralised.CONTROLLER_BASE's velocity bound, the safety
    layer on), lockstep with the policy barrier. The agents take no /clock: they act on their joint states'
    stamps, so they subscribe to nothing but their own arm's joint states and the pot's pose."""
    from clas.decentralised import CONTROLLER_BASE

    if sim_profile not in (None, "nominal"):
        raise ValueError(f"profile {profile.name}: the lifting scene has the nominal robot only, got {sim_profile!r}")
    if mode not in (None, "lockstep"):
        raise ValueError(f"profile {profile.name} runs lockstep only, got mode {mode!r}")
    if bag is not None:
        raise ValueError(f"profile {profile.name}: recording is not supported (the recorder knows the single-arm "
                         f"topics)")
    unknown = [n for n in without if n not in profile.nodes]
    if unknown or profile.bridge in without:
        raise ValueError(f"cannot leave out {unknown or [profile.bridge]} of profile {profile.name}")
    missing = [n for n in profile.nodes if n not in base and WILDCARD not in base]
    if missing:
        raise ValueError(f"profile {profile.name}: the params file has no section for {missing}")
    params = {node: node_section(base, node) for node in profile.nodes}
    bridge = params[profile.bridge]
    if bridge.get("scene", profile.task) != profile.task:
        raise ValueError(f"profile {profile.name} needs {profile.bridge} scene {profile.task}, got {bridge['scene']}")
    bridge["scene"] = profile.task
    if seed is not None:
        bridge["seed"] = int(seed)
    # The controller the ROS-free measurement chose (clas.decentralised.CONTROLLER_BASE, ControllerConfig names:
    # its "safety" is the node's "safety_layer").
    # The safety layer is on as deployed unless the params file turns it off (clas_lift_graph
    # --no-safety-layer: what the policy met in training, for comparison); the rest is fixed.
    fixed = {"action_space": "JV", "mode": "lockstep", "policy_rate": 20.0, "lockstep_policy_barrier": True,
             **{k: v for k, v in CONTROLLER_BASE.items() if k != "safety"}}
    for node in profile.nodes:
        kind, _, index = node.rpartition("_")
        if kind not in ("controller", "clas_agent"):
            continue
        section, ns = params[node], f"arm_{int(index)}"
        if section.get("arm_namespace", ns) != ns:
            raise ValueError(f"{node} must run under {ns}, the params file sets {section['arm_namespace']!r}")
        section["arm_namespace"] = ns
        if kind == "clas_agent":
            section["agent"] = int(index)
            continue
        for key, value in fixed.items():
            if key in section and section[key] != value:
                raise ValueError(f"{node}: the CLAS policy needs {key} {value!r}, the params file sets {section[key]!r}")
            # A copy per node: one list shared by two sections is written as a YAML alias, which rcl refuses.
            section[key] = list(value) if isinstance(value, list) else value
        section.setdefault("safety_layer", CONTROLLER_BASE["safety"])
        section["use_sim_time"] = True
    nodes = [n for n in profile.nodes if n not in without]
    for node in nodes:
        schema_for(profile.executable_of(node)).config(
            {k: v for k, v in params[node].items() if k != "use_sim_time"})
    return {node: params[node] for node in nodes}


def _value(params: dict[str, Any], node: str, key: str) -> Any:
    """What ``node`` runs with: the merged file's value, else the node's default."""
    return params[node].get(key, schema_for(node).defaults()[key])


def apply_policy_controller_config(policy: dict[str, Any], controller: dict[str, Any], task: str) -> None:
    """Run the controller with the settings the policy was trained with (its policy.json).

    A setting the params file gives explicitly must agree: a policy trained for one joint
    velocity bound acts wrongly under another, so a disagreement is an error, not an override.
    """
    from policy_node.policy_store import controller_config, policy_dir, read_policy_info

    path = policy.get("policy_path") or str(policy_dir(policy.get("task", task), policy.get("action_space", "JV"),
                                                       robot_model=policy.get("robot_model", "panda")) / "model.zip")
    for key, value in controller_config(read_policy_info(Path(path))).items():
        if key in controller and float(controller[key]) != float(value):
            raise ValueError(f"policy {path} was trained with controller {key} {value}, "
                             f"the params file sets {controller[key]}")
        controller[key] = value


def apply_policy_camera_rate(policy: dict[str, Any], camera_rate: float) -> None:
    """The obstacle policy waits on sim time for each frame's latent, the push policy for its tracked
    box (policy_node.obstacle.frame_sync), so it must know the bridge's camera rate;
    ``camera_rate: 0`` in the params file opts out."""
    given = policy.get("camera_rate")
    if given is None:
        policy["camera_rate"] = camera_rate
    elif float(given) not in (0.0, camera_rate):
        raise ValueError(f"policy camera_rate {given} Hz differs from the sim_bridge's {camera_rate:g} Hz")


def apply_obstacle_policy_requirements(params: dict[str, Any], nodes: list[str]) -> None:
    """Run the controller's goal attractor as the obstacle policy was trained (on for RPL, off for
    VL) and the encoder node on the very weights the policy was trained with (its manifest)."""
    from policy_node.obstacle.runtime import DEFAULT_POLICY, deployment_requirements

    path = params["policy"].get("policy_path") or str(DEFAULT_POLICY)
    for node, needed in deployment_requirements(Path(path)).items():
        if node not in nodes:
            continue
        section = params.setdefault(node, {})
        for key, value in needed.items():
            given = section.get(key)
            if given not in (None, "") and given != value:
                raise ValueError(f"obstacle policy {path} needs {node} {key} {value!r}, "
                                 f"the params file sets {given!r}")
            section[key] = value


def write_params(params: dict[str, Any], path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump({n: {"ros__parameters": v} for n, v in params.items()},
                                   sort_keys=False))
    return path
