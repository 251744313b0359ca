"""``python -m clas.export --run-dir R --out DIR``: a CLAS run's execution-only weights, one file per part.

What decentralised execution needs (thesis §8.3: "the encoder would not be used during control") and
nothing else: per agent i its latent policy π_i (``agent_<i>_policy.pt``) and its decoder p_θi
(``agent_<i>_decoder.pt``), and the shared π_c (``central_policy.pt``), each a torch state dict. No replay,
no optimisers, no critics, no encoder, no prior. ``manifest.json`` records the source run and its
checkpoint's sha256, the environment steps trained, the run's configuration, the command, and every
file's sha256 and which agent may load it (:mod:`clas.agent` loads exactly its own three).

The checkpoint is read from a copy taken first (a running trainer rewrites ``checkpoint.pt`` in place).
"""
from __future__ import annotations

import argparse
import hashlib
import json
import shutil
import sys
import tempfile
from pathlib import Path
from typing import Any

import torch

MANIFEST = "manifest.json"
CENTRAL_FILE = "central_policy.pt"
FORMAT = "clas-execution/1"


def agent_policy_file(agent: int) -> str:
    return f"agent_{agent}_policy.pt"


def agent_decoder_file(agent: int) -> str:
    return f"agent_{agent}_decoder.pt"


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _prefixed(state: dict[str, torch.Tensor], prefix: str) -> dict[str, torch.Tensor]:
    """The entries of ``state`` under ``prefix``, without it (a sub-module's own state dict)."""
    part = {k[len(prefix):]: v.detach().clone() for k, v in state.items() if k.startswith(prefix)}
    if not part:
        raise ValueError(f"the checkpoint has no {prefix.rstrip('.')} weights")
    return part


def export(run_dir: Path, out: Path, command: str = "", checkpoint: str = "checkpoint.pt") -> dict[str, Any]:
    """Write ``out``'s part files and manifest from ``run_dir``'s ``checkpoint`` (``checkpoint.pt``, the last
    networks, or ``best.pt``, those of the best evaluation: :mod:`clas.train`); returns the manifest."""
    run_dir, out = Path(run_dir), Path(out)
    source = run_dir / checkpoint
    if not source.is_file():
        raise FileNotFoundError(f"{source} does not exist")
    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp) / "checkpoint.pt"
        shutil.copyfile(source, copy)
        checkpoint_sha = sha256(copy)
        state = torch.load(copy, map_location="cpu", weights_only=False)
    config = state["config"]
    if config.get("method") != "clas":
        raise ValueError(f"{source} is a {config.get('method')!r} run; only clas runs execute decentralised")
    n_agents = int(config["model"]["n_agents"])
    learner = state["learner"]
    parts: dict[str, tuple[dict[str, torch.Tensor], str]] = {
        CENTRAL_FILE: (_prefixed(learner["policies"], "central."), "all")}
    for i in range(n_agents):
        parts[agent_policy_file(i)] = (_prefixed(learner["policies"], f"agents.{i}."), f"agent {i}")
        parts[agent_decoder_file(i)] = (_prefixed(learner["model"], f"decoders.{i}."), f"agent {i}")
    out.mkdir(parents=True, exist_ok=True)
    files = {}
    for name, (weights, reader) in parts.items():
        torch.save(weights, out / name)
        files[name] = {"sha256": sha256(out / name), "loaded_by": reader}
    evaluation = [state["evaluation"]] if "evaluation" in state else state.get("evaluations", [])[-1:]
    manifest = {"format": FORMAT, "source_run": str(run_dir.resolve()), "checkpoint": checkpoint,
                "checkpoint_sha256": checkpoint_sha, "steps": int(state["steps"]),
                "episodes": state.get("episodes"), "evaluations": evaluation, "config": config,
                "command": command or f"python -m clas.export --run-dir {run_dir} --out {out}", "files": files}
    (out / MANIFEST).write_text(json.dumps(manifest, indent=1) + "\n")
    return manifest


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="clas.export", description=__doc__.splitlines()[0])
    p.add_argument("--run-dir", type=Path, required=True, help="a clas.train run directory (its checkpoint.pt)")
    p.add_argument("--out", type=Path, required=True, help="directory for the part files and manifest.json")
    p.add_argument("--checkpoint", choices=("checkpoint.pt", "best.pt"), default="checkpoint.pt",
                   help="the run's last networks or those of its best evaluation")
    args = p.parse_args(sys.argv[1:] if argv is None else argv)
    try:
        manifest = export(args.run_dir, args.out, "python -m clas.export " + " ".join(
            sys.argv[1:] if argv is None else argv), args.checkpoint)
    except (FileNotFoundError, ValueError, KeyError) as e:
        print(f"clas.export: {e}", file=sys.stderr)
        return 2
    size = sum((args.out / f).stat().st_size for f in manifest["files"])
    print(f"clas.export: {len(manifest['files'])} files, {size / 1024:.0f} KiB, from {manifest['steps']} steps "
          f"of {manifest['source_run']} -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
