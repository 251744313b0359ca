"""Shipped policies: ``policies/<task>/<space>/model.zip`` + ``policy.json``, and one manifest.

``policy.json`` is what the policy node checks a policy against its
parameters with: task, action space, observation spec (name, version,
layout), control rate and profile it was trained with. ``manifest.json`` (in
:data:`POLICY_ROOT`) lists every shipped policy with its training command,
steps and evaluation figures.
"""
from __future__ import annotations

import json
import shutil
from pathlib import Path

from panda_common.paths import data_path
from panda_common.tasks.observation import spec_by_name
from policy_node.train_record import training_metadata

POLICY_ROOT = data_path("policy_node", "policies")
MANIFEST = POLICY_ROOT / "manifest.json"


def policy_dir(task: str, action_space: str, root: Path = POLICY_ROOT, robot_model: str = "panda") -> Path:
    """``<root>/<task>/<space>`` for the Panda, ``<root>/<robot_model>/<task>/<space>`` for another arm."""
    base = Path(root) if robot_model == "panda" else Path(root) / robot_model
    return base / task / action_space


def policy_robot_model(info: dict) -> str:
    """The arm a policy was trained for (its observation spec records any but the Panda)."""
    return info.get("observation_spec", {}).get("robot_model", "panda")


def read_policy_info(model_path: Path) -> dict:
    """The ``policy.json`` next to a model file (clear error if missing)."""
    info_path = Path(model_path).with_name("policy.json")
    if not info_path.is_file():
        raise FileNotFoundError(f"{info_path} is missing: a policy needs its policy.json "
                                "(task, action space, observation spec)")
    return json.loads(info_path.read_text())


def controller_config(info: dict) -> dict:
    """The controller settings a policy was trained with (before they were recorded: velocity_scale 1.0)."""
    return dict(info.get("controller_config", {"velocity_scale": 1.0}))


def trained_settings(info: dict) -> dict:
    """:func:`policy_node.evaluation.evaluate`'s keyword arguments for a policy as it was trained (its
    policy.json or train.json): control rate, safety layer, box orientation in the observation, controller
    settings, robot."""
    spec = info["observation_spec"]
    return {"control_hz": int(info["control_hz"]), "safety": bool(info.get("safety_layer", False)),
            "box_orientation": spec["name"] == "push_pose", "controller_config": controller_config(info),
            "robot_model": spec.get("robot_model", "panda")}


def check_policy(info: dict, task: str, action_space: str, observation_spec: str,
                 robot_model: str = "panda") -> None:
    """Raise ValueError when a policy does not fit what the caller will feed and expect."""
    if info.get("task") != task:
        raise ValueError(f"policy is for task {info.get('task')!r}, configured task is {task!r}")
    if info.get("action_space") != action_space:
        raise ValueError(f"policy acts in action space {info.get('action_space')!r}, "
                         f"configured action space is {action_space!r}")
    spec_by_name(observation_spec, robot_model).check(info.get("observation_spec", {}))


def lineage(train: dict, max_depth: int = 16) -> dict | None:
    """``train["initialised_from"]`` with, nested under the same key, what that model was itself
    started from, as far back as the runs' records are still on disk."""
    source = train.get("initialised_from")
    if not source or max_depth <= 0:
        return source
    source = dict(source)
    try:
        earlier = training_metadata(Path(source["model"]))
    except (OSError, ValueError, KeyError):
        return source
    if "initialised_from" not in source and earlier.get("initialised_from"):
        source["initialised_from"] = lineage(earlier, max_depth - 1)
    return source


def ship(model_path: Path, evaluation: dict, root: Path = POLICY_ROOT) -> Path:
    """Copy a trained model (a run's model.zip or one of its checkpoints) into the policy tree with
    its policy.json; update the manifest."""
    model_path = Path(model_path)
    if model_path.is_dir():
        model_path = model_path / "model.zip"
    train = training_metadata(model_path)
    if train.get("status") == "running":
        raise ValueError(f"{model_path}: its run is still training; ship one of its checkpoints")
    robot_model = policy_robot_model(train)
    dest = policy_dir(train["task"], train["action_space"], root, robot_model)
    dest.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(model_path, dest / "model.zip")
    from policy_node.evaluation import json_safe

    figures = json_safe({k: v for k, v in evaluation.items() if k != "per_episode"})
    info = {key: train[key] for key in ("task", "action_space", "seed", "steps", "control_hz", "profile",
                                        "observation_spec", "command")}
    info["profile"] = {"nominal_rotor": "nominal"}.get(info["profile"], info["profile"])  # envs.LEGACY_PROFILES
    info["controller_config"] = controller_config(train)
    info["safety_layer"] = bool(train.get("safety_layer", False))
    if "initialised_from" in train:  # a run started from another run's checkpoint: every command
        info["initialised_from"] = lineage(train)
    info["evaluation"] = figures
    (dest / "policy.json").write_text(json.dumps(info, indent=2) + "\n")
    manifest_path = Path(root) / "manifest.json"
    manifest = json.loads(manifest_path.read_text()) if manifest_path.is_file() else {"policies": []}
    key = lambda p: (p["task"], p["action_space"], policy_robot_model(p))  # noqa: E731
    manifest["policies"] = [p for p in manifest["policies"] if key(p) != key(info)]
    manifest["policies"].append({"path": str((dest / "model.zip").relative_to(root)), **info})
    manifest["policies"].sort(key=key)
    manifest_path.write_text(json.dumps(manifest, indent=1) + "\n")
    return dest / "model.zip"
