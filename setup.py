"""ament_python package panda_rl: every node of the graph is one of its executables."""
import os
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "panda_rl"
PYTHON_PACKAGES = ("panda_common", "sim_bridge", "franka_bridge", "controller_node", "policy_node", "thor_tracker_node",
                   "vae_encoder_node", "bags", "panda_bringup", "cure", "clas")

# An executable is listed here only once it does real work.
EXECUTABLES = {
    "model_check": "sim_bridge.model_check:main", "graph": "panda_bringup.graph_cli:main", "graph_demo": "panda_bringup.demo:main", "demo_repeat": "panda_bringup.demo_repeat:main",
    "sim_bridge": "sim_bridge.node:main",
    "franka_bridge": "franka_bridge.node:main",
    "controller": "controller_node.node:main",
    "bag_recorder": "bags.recorder:main", "bag_replay": "bags.replay:main", "bag_metrics": "bags.metrics_cli:main", "bag_study": "panda_bringup.study:main",
    "obstacle_train": "policy_node.obstacle.cli:train_main", "obstacle_eval": "policy_node.obstacle.cli:eval_main", "obstacle_report": "policy_node.obstacle.cli:report_main", "obstacle_ship": "policy_node.obstacle.cli:ship_main", "obstacle_study": "policy_node.obstacle.cli:study_main", "obstacle_blind": "policy_node.obstacle.blind:main",
    "contact_stress": "policy_node.contact_stress:main",
    "vae_encoder": "vae_encoder_node.node:main", "vae_collect": "vae_encoder_node.cli:collect_main", "vae_train": "vae_encoder_node.cli:train_main", "vae_evaluate": "vae_encoder_node.cli:evaluate_main",
    "policy": "policy_node.node:main", "policy_train": "policy_node.cli:train_main", "policy_eval": "policy_node.cli:eval_main", "policy_study": "policy_node.cli:study_main",
    "thor_tracker": "thor_tracker_node.node:main",
    "cure_train": "cure.train:main", "cure_r1": "cure.r1:main", "cure_r2": "cure.r2:main", "cure_t51": "cure.t51:main", "cure_bench": "cure.bench:main",
    "clas_train": "clas.train:main", "clas_study": "clas.study:main", "clas_export": "clas.export:main",
    "clas_agent": "clas.agent_node:main", "lift_bridge": "sim_bridge.lift_node:main",
    "clas_lift_graph": "panda_bringup.lift_episode:main",
    "franka_episode": "panda_bringup.franka_episode:main",
}

# Shipped data, installed under share/panda_rl in the source layout (panda_common.paths reads it
# there): every file below a folder of one of these names, and the parameter schemas
# (parameters.yaml, <node>_parameters.yaml).
DATA_FOLDERS = {"config", "mjcf", "weights", "policies", "robots"}
SCHEMA_SUFFIX = "parameters.yaml"


def data_files() -> list[tuple[str, list[str]]]:
    """(share/panda_rl/<folder>, [files]) for every shipped data file of the Python packages."""
    here = Path(__file__).resolve().parent
    by_folder: dict[str, list[str]] = {}
    for package in PYTHON_PACKAGES:
        for folder, dirs, files in os.walk(here / package):
            dirs[:] = sorted(d for d in dirs if d != "__pycache__")
            rel = Path(folder).relative_to(here)
            in_data = DATA_FOLDERS.intersection(rel.parts)
            shipped = sorted(f for f in files if (in_data or f.endswith(SCHEMA_SUFFIX))
                             and not f.endswith((".py", ".pyc")))
            if shipped:
                by_folder.setdefault(f"share/{PACKAGE}/{rel.as_posix()}", []).extend(
                    (rel / f).as_posix() for f in shipped)
    return sorted(by_folder.items())


setup(
    name=PACKAGE,
    version="0.1.0",
    packages=[p for p in find_packages(exclude=("test", "test.*"))
              if p.split(".")[0] in PYTHON_PACKAGES],
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        *data_files(),
    ],
    include_package_data=True,
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="panda_rl developers",
    maintainer_email="dev@panda-rl.org",
    description="Learning state and action spaces for a Franka Emika Panda, as a ROS 2 node graph.",
    license="Apache-2.0",
    entry_points={"console_scripts": [f"{name} = {target}" for name, target in EXECUTABLES.items()]},
)
