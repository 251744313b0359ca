"""Training sweeps on Ray: every run of a study is one Ray task, on this machine or on a cluster.

A :class:`Sweep` is a list of :class:`RunSpec` (a run's name, which is its directory under the
sweep's root, its training command, its evaluation command, its step budget and its resources).
Each run is a Ray task that reserves ``num_cpus`` (and ``num_gpus``) and runs the training and
then the evaluation as child processes of the worker, in a scratch directory of the node it
landed on. Nothing assumes a shared filesystem: the driver sends a run's files as it has them
(a killed run's last checkpoint) with the task, the task sends each new checkpoint back while it
trains, and returns the run's whole directory (records, evaluation, model, checkpoints, log) when
it ends. Everything travels through Ray (a ``ray.util.queue.Queue`` and the task's return value);
the driver alone writes under the sweep's root.

Idempotent and resumable: a run whose ``sweep.json`` says ``done`` is not submitted again; a run
that was killed (the driver stopped, a node lost) resumes from the last checkpoint that reached
the driver (:data:`RESUME`: PPO restarts from its last ``checkpoints/ppo_<N>_steps.zip`` for the
steps that are left; TD3 from its last checkpoint with the replay buffer; CuRe's ``cure.train`` and
CLAS's ``clas.train`` from their ``checkpoint.pt``, which holds the replay). Where a trainer keeps its
checkpoints, and what is not kept once a run is done (the replay buffers), is its :class:`Layout`. A run that fails is
recorded with its error (``sweep.json``, ``train.log``) and the others go on.

Progress: one tqdm bar over the steps of the sweep (rate and ETA from it), with runs done,
running and failed; the tasks report their steps from the run's ``episodes.csv``.
"""
from __future__ import annotations

import io
import json
import os
import re
import shutil
import subprocess
import sys
import tarfile
import tempfile
import time
import traceback
import zipfile
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import argparse

    from ray.util.queue import Queue

RECORD = "sweep.json"  # the driver's record of a run: status done / failed, node, error
POLL_S = 1.0  # how often a task looks at its run's progress and checkpoints
ERROR_TAIL = 4000  # characters of a failed run's log kept in its record
NODE_RETRIES = 2  # resubmissions of a run whose worker or node died (from its last synced checkpoint)


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep. ``train`` and ``evaluate`` are ``python -m`` argument lists in which
    ``{run}`` stands for the run's directory on the node that runs it; ``--steps`` is added by the
    sweep (the budget, or what is left of it on resume)."""

    name: str  # the run's directory under the sweep's root, e.g. "reach/JV/seed0"
    train: tuple[str, ...]
    steps: int
    trainer: str = "ppo"  # how a killed run resumes (RESUME)
    evaluate: tuple[str, ...] = ()
    num_cpus: float = 1.0
    num_gpus: float = 0.0

    def __post_init__(self) -> None:
        if self.trainer not in RESUME:
            raise ValueError(f"run {self.name}: trainer must be one of {', '.join(RESUME)}, got {self.trainer!r}")
        if self.steps < 1 or not self.train or self.num_cpus < 0 or self.num_gpus < 0:
            raise ValueError(f"run {self.name}: needs a training command, steps >= 1 and resources >= 0")
        if Path(self.name).is_absolute() or ".." in Path(self.name).parts:
            raise ValueError(f"run {self.name}: the name must be a relative path inside the sweep's root")


@dataclass
class RunResult:
    name: str
    status: str  # done, failed, skipped (done before this sweep)
    node: str = ""
    wall_s: float = 0.0
    resumed_from: int | None = None  # the checkpoint's step count, when the run resumed
    error: str = ""


def _ppo_resume(run: Path, spec: RunSpec) -> list[str] | None:
    """The training arguments for a PPO run in ``run``: fresh, resumed from its last checkpoint,
    or None when its training already finished (only the evaluation is left)."""
    record = run / "train.json"
    if (run / "model.zip").is_file() and record.is_file() and "status" not in json.loads(record.read_text()):
        return None
    done = last_checkpoint(run, r"ppo_(\d+)_steps\.zip")
    if done is None:
        return ["--steps", str(spec.steps)]
    steps, path = done
    # policy_train --resume continues model.zip for --steps more steps; the episodes logged after the
    # checkpoint are dropped, as they are trained again.
    shutil.copyfile(path, run / "model.zip")
    _truncate_csv(run / "episodes.csv", steps)
    # A run killed after its last checkpoint only saves it as its model (--steps 0).
    return ["--resume", "--steps", str(max(spec.steps - steps, 0))]


def _td3_resume(run: Path, spec: RunSpec) -> list[str] | None:
    record = run / "train.json"
    if (run / "model.zip").is_file() and record.is_file():
        return None
    resume = ["--resume"] if last_checkpoint(run, r"td3_(\d+)_steps\.zip") else []
    return [*resume, "--steps", str(spec.steps)]


def _cure_resume(run: Path, spec: RunSpec) -> list[str] | None:
    """cure.train resumes by itself from the run's ``checkpoint.pt`` (networks, optimizers, replay,
    random states) for the whole budget; None when its training of that budget already finished."""
    record = run / "train.json"
    if (run / "model.pt").is_file() and record.is_file() and json.loads(record.read_text())["env_steps"] >= spec.steps:
        return None
    return ["--steps", str(spec.steps)]


def _cure_resumed_from(run: Path) -> int | None:
    """The env steps of the checkpoint cure.train (or clas.train) resumed from, as its own record says
    (None: fresh)."""
    try:
        return json.loads((run / "train.json").read_text()).get("resumed_from")
    except (OSError, ValueError):  # no record: the training did not end
        return None


def _clas_resume(run: Path, spec: RunSpec) -> list[str] | None:
    """clas.train, like cure.train, resumes by itself from the run's ``checkpoint.pt`` (with the replay);
    None when its ``train.json`` says the budget was trained."""
    try:
        if json.loads((run / "train.json").read_text())["steps"] >= spec.steps:
            return None
    except (OSError, ValueError, KeyError):
        pass
    return ["--steps", str(spec.steps)]


RESUME = {"ppo": _ppo_resume, "td3": _td3_resume, "cure": _cure_resume, "clas": _clas_resume}


@dataclass(frozen=True)
class Layout:
    """Where a trainer's run directory keeps what the sweep moves besides its records (the top-level
    JSON and CSV files; ``episodes.csv``, whose first column is the env steps, is the progress).
    Globs are relative to the run's directory."""

    checkpoints: tuple[str, ...] = ("checkpoints/*",)  # sent to the driver whenever one changes
    records: tuple[str, ...] = ()  # sent along with them (beside the top-level JSON and CSV files)
    drop_when_done: tuple[str, ...] = ("checkpoints/*replay_buffer*",)  # not kept once the run is done
    # For a trainer that resumes without --resume: the step count it resumed from, read after it ran.
    resumed_from: Callable[[Path], int | None] | None = None


# PPO and TD3 (policy_train, obstacle_train) keep the default layout. cure.train replaces one
# checkpoint.pt (with the replay) in place and logs TensorBoard events beside it; once done, its
# model.pt (no replay) is what stays.
# clas.train too replaces one checkpoint.pt in place; it stays once the run is done (its replay of a
# smoke-scale run is ~15 MB), as clas.report and the evaluation-only ablations load the run from it.
LAYOUTS = {"cure": Layout(checkpoints=("checkpoint.pt",), records=("tb/*",), drop_when_done=("checkpoint.pt",),
                          resumed_from=_cure_resumed_from),
           "clas": Layout(checkpoints=("checkpoint.pt",), records=("tb/*",), drop_when_done=(),
                          resumed_from=_cure_resumed_from)}


def layout(trainer: str) -> Layout:
    return LAYOUTS.get(trainer, Layout())


def last_checkpoint(run: Path, pattern: str) -> tuple[int, Path] | None:
    """(steps, path) of the newest checkpoint under ``run/checkpoints`` whose name matches."""
    found = []
    for path in (Path(run) / "checkpoints").glob("*"):
        m = re.fullmatch(pattern, path.name)
        if m and zipfile.is_zipfile(path):
            found.append((int(m.group(1)), path))
    return max(found) if found else None


def _truncate_csv(path: Path, steps: int) -> None:
    """Keep the header and the rows whose first column (env steps) is at most ``steps``."""
    if not path.is_file():
        return
    lines = path.read_text().splitlines(keepends=True)
    kept = lines[:1] + [line for line in lines[1:] if line.split(",", 1)[0].isdigit() and int(line.split(",", 1)[0]) <= steps]
    path.write_text("".join(kept))


def run_steps(run: Path) -> int:
    """Env steps a run has reached, from the last row of its ``episodes.csv`` (0 before the first)."""
    path = Path(run) / "episodes.csv"
    try:
        with open(path, "rb") as f:
            f.seek(max(f.seek(0, os.SEEK_END) - 512, 0))
            last = f.read().decode(errors="replace").strip().splitlines()[-1]
        return int(last.split(",", 1)[0])
    except (OSError, IndexError, ValueError):
        return 0


def pack(run: Path, paths: list[Path] | None = None, exclude: tuple[str, ...] = ()) -> bytes:
    """A run's files (all, or ``paths``) as an uncompressed tar (models and checkpoints are zips already)."""
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w") as tar:
        for path in sorted(set(paths) if paths is not None else Path(run).rglob("*")):
            if path.is_file() and not any(re.search(x, path.name) for x in exclude):
                # One open file for its size and its bytes: a checkpoint that its trainer replaces
                # (renames into place) meanwhile is packed whole, as it was when opened.
                with open(path, "rb") as f:
                    tar.addfile(tar.gettarinfo(arcname=str(path.relative_to(run)), fileobj=f), f)
    return buf.getvalue()


PART = ".sweep-part"  # a file being unpacked, renamed into place when whole


def unpack(data: bytes, run: Path) -> None:
    """Each file is written beside its place and renamed into it (with its time stamp), so a driver
    killed while it writes a checkpoint that came back keeps the previous one whole."""
    run = Path(run)
    run.mkdir(parents=True, exist_ok=True)
    for stale in run.rglob(f"*{PART}"):
        stale.unlink()  # left by a driver killed mid-write
    if not data:
        return
    with tarfile.open(fileobj=io.BytesIO(data), mode="r") as tar:
        for member in tar.getmembers():
            member = tarfile.data_filter(member, str(run))  # refuses paths out of the run's directory
            if not member.isfile():
                continue
            target = run / member.name
            target.parent.mkdir(parents=True, exist_ok=True)
            part = target.with_name(target.name + PART)
            with tar.extractfile(member) as src, open(part, "wb") as dst:
                shutil.copyfileobj(src, dst)
            os.utime(part, (member.mtime, member.mtime))
            os.replace(part, target)


def _execute(spec: RunSpec, payload: bytes, queue: Queue, attempt: int = 0) -> dict:
    """The Ray task of one run: train (fresh or resumed) and evaluate in a scratch directory,
    report progress and new checkpoints through ``queue``, return the run's directory. ``attempt``
    counts the run's resubmissions; it orders the checkpoints that reach the driver."""
    import ray

    node = ray.get_runtime_context().get_node_id()
    files = layout(spec.trainer)
    scratch = Path(tempfile.mkdtemp(prefix="sweep-"))
    run = scratch / spec.name
    start, resumed = time.time(), None
    result = {"name": spec.name, "node": node, "status": "failed", "error": ""}
    try:
        unpack(payload, run)
        train_args = RESUME[spec.trainer](run, spec)
        commands = []
        if train_args is not None:
            if "--resume" in train_args:
                resumed = max(run_steps(run), (last_checkpoint(run, r"\w+?_(\d+)_steps\.zip") or (0,))[0])
            commands.append([*_fill(spec.train, scratch, run), *train_args])
        if spec.evaluate:
            commands.append(_fill(spec.evaluate, scratch, run))
        with open(run / "train.log", "a") as log:
            for argv in commands:
                log.write(f"$ {' '.join(argv)}\n")
                log.flush()
                code = _watch(subprocess.Popen([sys.executable, "-m", *argv], stdout=log, stderr=subprocess.STDOUT,
                                               cwd=os.getcwd()), spec, run, queue, attempt)
                if code != 0:
                    result["error"] = f"{argv[0]} exited with {code}:\n" + _tail(run / "train.log")
                    break
            else:
                result["status"] = "done"
        if train_args is not None and resumed is None and files.resumed_from is not None:
            resumed = files.resumed_from(run)
    except Exception:  # noqa: BLE001 - the run's error goes into its record; the sweep goes on
        result["error"] = traceback.format_exc()
    dropped = {p for g in files.drop_when_done for p in run.glob(g)} if result["status"] == "done" else set()
    result.update(wall_s=round(time.time() - start, 1), resumed_from=resumed,
                  files=pack(run, [p for p in run.rglob("*") if p not in dropped]))
    shutil.rmtree(scratch, ignore_errors=True)
    return result


def _fill(argv: tuple[str, ...], scratch: Path, run: Path) -> list[str]:
    return [a.replace("{run}", str(run)).replace("{root}", str(scratch)) for a in argv]


def _tail(path: Path) -> str:
    text = path.read_text(errors="replace") if path.is_file() else ""
    return text[-ERROR_TAIL:]


def _send(queue: Queue, kind: str, name: str, value: int | tuple[bytes, list[str]], order: tuple[int, int]) -> None:
    """A message for the driver, handed to the queue's actor without waiting for it: a task blocked
    in ray.get (as Queue.put is) gives its CPUs back to Ray, which starts another run on them, so a
    sweep would run more runs at once than its CPUs. Unawaited calls to the (async) queue actor can
    run out of order; ``order`` (attempt, time) lets the driver drop a stale checkpoint."""
    queue.actor.put_nowait.remote((kind, name, value, order))


def _watch(proc: subprocess.Popen, spec: RunSpec, run: Path, queue: Queue, attempt: int = 0) -> int:
    """Wait for a child process, sending the run's steps and each new checkpoint to the driver."""
    synced: dict[Path, float] = {}
    files = layout(spec.trainer)
    while True:
        code = proc.poll()
        _send(queue, "progress", spec.name, run_steps(run), (attempt, time.monotonic_ns()))
        checkpoints = [p for g in files.checkpoints for p in run.glob(g) if p.is_file()]
        # The time stamps before packing: a checkpoint replaced while it is packed is sent again.
        stamps = {p: p.stat().st_mtime for p in checkpoints}
        fresh = [p for p in checkpoints if synced.get(p) != stamps[p] and _complete(p)]
        if fresh:
            records = [p for p in run.iterdir() if p.is_file() and p.suffix in (".json", ".csv")]
            records += [p for g in files.records for p in run.glob(g) if p.is_file()]
            # The names present let the driver drop the checkpoints the trainer deleted (older TD3 buffers).
            _send(queue, "sync", spec.name, (pack(run, fresh + records), sorted(p.name for p in checkpoints)),
                  (attempt, time.monotonic_ns()))
            synced.update({p: stamps[p] for p in fresh})
        if code is not None:
            return code
        try:
            proc.wait(timeout=POLL_S)  # returns as soon as the child ends
        except subprocess.TimeoutExpired:
            pass


def _complete(path: Path) -> bool:
    """A checkpoint that has been written whole (a zip whose directory is readable, or a pickle
    that the trainer renamed into place)."""
    if ".tmp" in path.suffixes:
        return False
    return zipfile.is_zipfile(path) if path.suffix == ".zip" else True


def read_record(run: Path) -> dict:
    path = Path(run) / RECORD
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return {}


@dataclass
class Sweep:
    """Runs ``specs`` on Ray; their directories land under ``root`` on this machine.

    ``address``: ``local`` starts a Ray of ``num_cpus`` CPUs (default: this machine's cores) for
    this sweep alone; ``auto`` or ``HOST:PORT`` joins a running cluster (``ray start``)."""

    specs: list[RunSpec]
    root: Path
    address: str = "local"
    num_cpus: int | None = None
    progress: bool = True
    results: dict[str, RunResult] = field(default_factory=dict)

    def __post_init__(self) -> None:
        names = [s.name for s in self.specs]
        if len(set(names)) != len(names):
            raise ValueError(f"run names must be unique, got {sorted(n for n in names if names.count(n) > 1)}")
        self.root = Path(self.root)

    def pending(self) -> list[RunSpec]:
        return [s for s in self.specs if read_record(self.root / s.name).get("status") != "done"]

    def run(self) -> dict[str, RunResult]:
        """Run every spec not done yet; returns a result per spec (``skipped``: done before)."""
        todo = self.pending()
        self.results = {s.name: RunResult(s.name, "skipped") for s in self.specs if s not in todo}
        if not todo:
            return self.results
        import ray
        from ray.util.queue import Empty, Queue
        from tqdm import tqdm

        started = connect(self.address, self.num_cpus)
        try:
            queue = Queue(actor_options={"num_cpus": 0})
            task = ray.remote(_execute)
            specs = {s.name: s for s in todo}
            retries = dict.fromkeys(specs, 0)
            steps = dict.fromkeys(specs, 0)
            running: set[str] = set()
            latest: dict[str, tuple[int, int]] = {}  # the order of the last checkpoint taken per run

            def submit(spec: RunSpec):
                run = self.root / spec.name
                payload = pack(run, exclude=(rf"^{RECORD}$",)) if run.is_dir() else b""
                return task.options(num_cpus=spec.num_cpus, num_gpus=spec.num_gpus, max_retries=0,
                                    name=f"sweep:{spec.name}").remote(spec, payload, queue, retries[spec.name])

            pending = {submit(s): s.name for s in todo}
            bar = tqdm(total=sum(s.steps for s in todo), unit="step", dynamic_ncols=True, disable=not self.progress,
                       desc=f"sweep {len(todo)} runs", file=sys.stderr, mininterval=2.0)

            def show() -> None:
                failed = sum(r.status == "failed" for r in self.results.values())
                done = sum(r.status in ("done", "skipped") for r in self.results.values())
                bar.set_postfix_str(f"done {done}/{len(self.specs)}, running {len(running)}, failed {failed}",
                                    refresh=False)
                bar.update(sum(min(steps[n], specs[n].steps) for n in specs) - bar.n)  # redraws at mininterval

            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1, timeout=POLL_S)
                try:
                    messages = queue.get_nowait_batch(queue.qsize())
                except Empty:
                    messages = []
                for kind, name, value, order in messages:
                    if name not in set(pending.values()):
                        continue  # sent by a run that has ended meanwhile: its result has it all
                    if kind == "progress":
                        running.add(name)
                        steps[name] = max(steps[name], value)
                    elif kind == "sync" and order > latest.get(name, (-1, 0)):
                        latest[name] = order
                        data, names = value
                        unpack(data, self.root / name)
                        for old in (self.root / name / "checkpoints").glob("*"):
                            if old.name not in names:
                                old.unlink()
                for ref in ready:
                    name = pending.pop(ref)
                    running.discard(name)
                    try:
                        out = ray.get(ref)
                    except ray.exceptions.RayTaskError as e:  # the task itself raised: its traceback
                        out = {"name": name, "status": "failed", "error": re.sub(r"\x1b\[[0-9;]*m", "", str(e))}
                    except ray.exceptions.RayError as e:  # its worker or node died: resume elsewhere
                        if retries[name] < NODE_RETRIES:
                            retries[name] += 1
                            print(f"run {name}: {type(e).__name__}; resubmitted from its last checkpoint",
                                  file=sys.stderr)
                            pending[submit(specs[name])] = name
                            continue
                        out = {"name": name, "status": "failed", "error": f"{type(e).__name__}: {e}"}
                    self._finish(out, specs[name].trainer)
                    if out["status"] == "done":
                        steps[name] = specs[name].steps
                    else:
                        print(f"run {name} failed:\n{out['error']}", file=sys.stderr)
                show()
            bar.close()
        finally:
            if started:
                ray.shutdown()
        return self.results

    def _finish(self, out: dict, trainer: str) -> None:
        run = self.root / out["name"]
        if out.get("files"):
            unpack(out["files"], run)
        if out["status"] == "done":
            for pattern in layout(trainer).drop_when_done:
                for buffer in run.glob(pattern):
                    buffer.unlink()  # only a killed run needs it
        result = RunResult(out["name"], out["status"], out.get("node", ""), out.get("wall_s", 0.0),
                           out.get("resumed_from"), out.get("error", ""))
        run.mkdir(parents=True, exist_ok=True)
        (run / RECORD).write_text(json.dumps(asdict(result), indent=1) + "\n")
        self.results[out["name"]] = result


def connect(address: str, num_cpus: int | None = None) -> bool:
    """``ray.init`` for a sweep; True when it started a Ray of its own (which the sweep shuts down).
    The dashboard stays off; the workers' output (the runs log to files) is not copied here."""
    import logging

    import ray

    if ray.is_initialized():
        return False
    if address == "local":
        # The workers import this project from where the driver does (on a cluster, each node has it
        # installed and on its path: docs/sweeps.md).
        here = str(Path(__file__).resolve().parents[1])
        path = os.pathsep.join(p for p in (here, os.environ.get("PYTHONPATH", "")) if p)
        # address="local": a Ray of its own even if another runs on this machine (ray start).
        ray.init(address="local", num_cpus=num_cpus or os.cpu_count(), include_dashboard=False, log_to_driver=False,
                 logging_level=logging.WARNING, configure_logging=True,
                 runtime_env={"env_vars": {"PYTHONPATH": path}})
    else:
        if num_cpus is not None:
            raise ValueError("--num-cpus applies to --ray-address local; a cluster's nodes say their own (ray start --num-cpus)")
        ray.init(address=address, log_to_driver=False, logging_level=logging.WARNING)
    return True


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The sweep options every study command takes."""
    p.add_argument("--ray-address", default="local",
                   help="local: start a Ray on this machine (--num-cpus); auto or HOST:PORT: join a cluster")
    p.add_argument("--num-cpus", type=int, default=None, help="CPUs of the local Ray (default: this machine's cores)")
    p.add_argument("--cpus-per-run", type=float, default=1.0, help="CPUs each run reserves")
    p.add_argument("--gpus-per-run", type=float, default=0.0, help="GPUs each run reserves")


def summary(results: dict[str, RunResult]) -> str:
    counts = {s: sum(r.status == s for r in results.values()) for s in ("done", "skipped", "failed")}
    return (f"sweep: {counts['done']} runs done, {counts['skipped']} done before, {counts['failed']} failed"
            + "".join(f"\n  failed: {r.name} ({r.error.strip().splitlines()[-1] if r.error.strip() else '?'})"
                      for r in results.values() if r.status == "failed"))
