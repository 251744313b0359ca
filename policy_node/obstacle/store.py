"""Shipping an obstacle policy: a training run, the encoder it was trained with, and its evaluation.

``policies/<mode>/``: ``model.zip`` (the run's TD3 policy), ``vae_encoder.pt`` (a copy of the
run's encoder: the latent the policy saw must be the latent it is deployed with) and
``manifest.json`` (training record, hashes, evaluation summary and every evaluated episode).

A run's zip is a :class:`~policy_node.obstacle.per_td3.PERTD3`'s: its pickled data holds this
project's replay buffer class and exploration noise, which only this tree can unpickle. The
shipped zip is SB3's plain TD3 (:func:`save_plain`): the same networks and hyperparameters,
loaded by ``stable_baselines3.TD3.load`` anywhere. :func:`load_policy` loads either for acting.
"""
from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path
from typing import TYPE_CHECKING

from panda_common.paths import data_path
from panda_common.tasks.obstacle_observation import POSITION_CENTRE

if TYPE_CHECKING:
    from stable_baselines3 import TD3

POLICY_ROOT = data_path("policy_node", "obstacle", "policies")
ALGORITHM = "TD3 + prioritized replay (policy_node.obstacle.per_td3.PERTD3), saved as SB3's plain TD3"
# What a PERTD3 zip pickles of this project, replaced on loading by what a plain TD3 has.
PLAIN_TD3_OBJECTS = {"replay_buffer_class": None, "replay_buffer_kwargs": {}, "action_noise": None}
# PERTD3's own training settings: attributes a plain TD3 does not have (in the run's train.json).
PERTD3_SETTINGS = ("beta0", "beta_steps", "actor_learning_rate", "actor_starts")


def _sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def load_policy(path: str | Path, device: str = "cpu") -> TD3:
    """An obstacle policy zip, shipped or a run's, as SB3's plain TD3 to act with (``predict``);
    nothing of this project is unpickled. To train on, load a run's zip with PERTD3."""
    from stable_baselines3 import TD3
    return TD3.load(path, device=device, custom_objects=PLAIN_TD3_OBJECTS)


def save_plain(src: str | Path, dest: str | Path) -> None:
    """The zip ``src`` re-saved at ``dest`` as SB3's plain TD3: policy and optimiser weights,
    spaces and TD3 hyperparameters; no replay buffer, noise or PERTD3 setting."""
    model = load_policy(src)
    # Unset, a loaded TD3 builds SB3's own ReplayBuffer.
    model.save(dest, exclude=["replay_buffer_class", *PERTD3_SETTINGS])


def ship(run_dir: Path, evaluations: list[dict], root: Path = POLICY_ROOT) -> Path:
    """Copy ``run_dir``'s policy and encoder into ``root/<mode>/`` with a manifest.

    ``evaluations``: the list ``obstacle_eval --json`` writes; the run's own entry (by name) must
    be in it; a baseline entry, if present, is kept beside it for comparison.
    """
    run_dir = Path(run_dir)
    train = json.loads((run_dir / "train.json").read_text())
    mode = train["config"]["mode"]
    # The deployed latent's evaluation; the ablations (obstacle_eval --latent) are not the policy's record.
    own = [e for e in evaluations if e.get("name") == run_dir.name and e.get("latent", "real") == "real"]
    if not own:
        raise ValueError(f"no evaluation of run {run_dir.name} among {[e.get('name') for e in evaluations]}")
    encoder = Path(train["encoder"]["weights"])
    if not encoder.is_file() or _sha256(encoder) != train["encoder"]["sha256"]:
        raise ValueError(f"the run's encoder {encoder} is missing or changed since training")
    dest = Path(root) / mode
    dest.mkdir(parents=True, exist_ok=True)
    # The checkpoint that was evaluated is the one shipped (final or best on validation).
    checkpoint = own[0].get("checkpoint", "model.zip")
    save_plain(run_dir / checkpoint, dest / "model.zip")
    shutil.copyfile(encoder, dest / "vae_encoder.pt")
    c = POSITION_CENTRE
    manifest = {
        "policy": "model.zip", "policy_sha256": _sha256(dest / "model.zip"),
        "algorithm": ALGORITHM, "mode": mode, "action_space": "RMP", "env": train["env"],
        "controller": train.get("controller", {}),
        "observation": f"s_r = [q - Q_NEUTRAL, qd / 2, 2 (x - c), 2 xd, z ({train['env']['latent_dim']}), "
                       f"2 (x_g - c)], c = ({c[0]:g}, {c[1]:g}, {c[2]:g}) m",
        "encoder": {"weights": "vae_encoder.pt", "sha256": _sha256(dest / "vae_encoder.pt"),
                    "source": f"{encoder} (the encoder the run was trained with)"},
        "checkpoint": checkpoint,
        "training": {k: v for k, v in train.items() if k not in ("env", "controller", "encoder", "baseline")},
        "evaluation": [{k: v for k, v in e.items() if k != "episodes"}
                       for e in evaluations if e.get("mode") == "baseline" or e is own[0]],
        "evaluation_episodes": own[0]["episodes"],
    }
    (dest / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n")
    return dest / "model.zip"
