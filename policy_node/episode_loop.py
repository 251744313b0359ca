"""The episode loop of the off-policy trainers that own their environment loop (CuRe, CLAS).

Whole episodes until a step budget (or a number of episodes), an evaluation at the first episode end
past each ``eval_every`` steps, a checkpoint every ``checkpoint_every`` episodes and at the end, a
progress bar and TensorBoard scalars at the trainer's step count. A subclass says how to run and
evaluate an episode, how to save, and what to do with each episode's and evaluation's figures.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from pathlib import Path
from typing import Any


class EpisodeLoop(ABC):
    """Base of a trainer. The subclass sets ``run_dir`` (None: nothing saved), ``writer`` (a
    TensorBoard SummaryWriter or None), ``progress``, ``episodes``, ``next_eval`` and ``evaluations``,
    and defines :attr:`step_count`, :meth:`run_episode`, :meth:`evaluate` and :meth:`save`."""

    run_dir: Path | None
    writer: Any
    progress: bool
    episodes: int
    next_eval: int
    evaluations: list[dict]
    checkpoint_name = "checkpoint.pt"
    step_unit = "step"

    @property
    @abstractmethod
    def step_count(self) -> int:
        """The steps the budget counts (environment or agent steps)."""

    @abstractmethod
    def run_episode(self) -> dict[str, Any]:
        """One training episode; its figures for on_episode and the progress bar."""

    @abstractmethod
    def evaluate(self) -> dict[str, Any]:
        """One scheduled evaluation's figures."""

    @abstractmethod
    def save(self, path: Path) -> None:
        """A checkpoint a run resumes from."""

    def on_episode(self, info: dict[str, Any]) -> None:
        """After each training episode (before any evaluation): ``info`` is run_episode's."""

    def on_evaluation(self, result: dict[str, Any]) -> None:
        """After each scheduled evaluation, appended to ``evaluations`` already."""

    def on_finish(self) -> None:
        """After the final checkpoint of a run with a run_dir."""

    def postfix(self, info: dict[str, Any]) -> dict[str, str]:
        """The progress bar's figures after an episode."""
        return {}

    def run_loop(self, total: int, max_episodes: int | None, eval_every: int, checkpoint_every: int) -> list[dict]:
        bar = None
        if self.progress:
            from tqdm import tqdm
            bar = tqdm(total=total, initial=self.step_count, unit=self.step_unit, dynamic_ncols=True)
        done_episodes = 0
        try:
            while self.step_count < total and (max_episodes is None or done_episodes < max_episodes):
                before = self.step_count
                info = self.run_episode()
                done_episodes += 1
                self.on_episode(info)
                if self.step_count >= self.next_eval:
                    result = self.evaluate()
                    self.evaluations.append(result)
                    self.on_evaluation(result)
                    # Past several intervals at once (a long episode): the next one after this step.
                    self.next_eval += eval_every * (1 + (self.step_count - self.next_eval) // eval_every)
                if self.run_dir is not None and self.episodes % checkpoint_every == 0:
                    self.save(self.run_dir / self.checkpoint_name)
                if bar is not None:
                    bar.update(self.step_count - before)
                    bar.set_postfix(**self.postfix(info))
        finally:
            if bar is not None:
                bar.close()
        if self.run_dir is not None:
            self.save(self.run_dir / self.checkpoint_name)
            self.on_finish()
        if self.writer is not None:
            self.writer.flush()
        return self.evaluations

    def log(self, values: dict[str, float]) -> None:
        if self.writer is not None:
            for key, value in values.items():
                self.writer.add_scalar(key, value, self.step_count)
