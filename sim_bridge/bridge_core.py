"""The sim bridge without ROS: a simulated Panda behind a robot-side command interface.

:class:`BridgeCore` is what the ``sim_bridge`` node wraps: it owns the
:class:`~sim_bridge.simulation.PandaSim`, feeds commands through
:class:`~sim_bridge.robot_side.RobotSide` and keeps the counters of
``msg_defs/BridgeStatus``. Both timing modes use the same :meth:`step`:

- lockstep: the node calls :meth:`submit` then :meth:`step` once per received
  command (valid or not: a rejected command still advances the robot by one
  step with the last valid command held, as 1 ms passes on a real robot);
- realtime: a wall-clock loop calls :meth:`step` every 1 ms and
  :meth:`submit` runs whenever a command arrives; a step without a new
  command since the previous step holds the last one and counts as late.

A physics fault (:mod:`sim_bridge.physics_faults`) ends the episode: :meth:`step` reports
``sim_unstable`` once, and the robot side brakes until :meth:`reset`.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from sim_bridge.obstacles import KINDS
from sim_bridge.profiles import DynamicsProfile
from sim_bridge.robot_side import DEFAULT_BRAKE_DAMPING, DEFAULT_WATCHDOG_PERIOD, Event, RobotSide
from sim_bridge.simulation import PHYSICS_DT, Episode, PandaSim

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

MODES = ("lockstep", "realtime")


@dataclass
class Counters:
    steps: int = 0
    commands_late: int = 0  # realtime: steps that held the previous command; lockstep: states republished
    steps_missed: int = 0  # realtime: steps late (begun over a period after due) or skipped (sim_bridge.pacing)
    obstacle_collisions: int = 0  # obstacle scene: contacts of the arm with an obstacle begun
    physics_faults: int = 0  # episodes ended by a physics fault (sim_bridge.physics_faults)


class BridgeCore:
    def __init__(self, task: str = "reach", profile: str | DynamicsProfile = "nominal", seed: int = 0,
                 n_obstacles: int = 1,
                 watchdog_period: float = DEFAULT_WATCHDOG_PERIOD,
                 brake_damping: tuple[float, ...] = DEFAULT_BRAKE_DAMPING, torque_rate_limit: bool = True,
                 mujoco_timestep: float | None = None, robot_model: str = "panda",
                 obstacle_layout: str = "centred", obstacle_shapes: tuple[str, ...] | None = None) -> None:
        self.profile = profile
        self.robot_model = robot_model
        self.n_obstacles, self.obstacle_layout = n_obstacles, obstacle_layout
        self.obstacle_shapes = tuple(obstacle_shapes) if obstacle_shapes else KINDS
        self.mujoco_timestep = mujoco_timestep
        self.sim = PandaSim(task, seed, profile=profile, n_obstacles=n_obstacles, mujoco_timestep=mujoco_timestep,
                            robot_model=robot_model, obstacle_layout=obstacle_layout,
                            obstacle_shapes=self.obstacle_shapes)
        self.robot = RobotSide(watchdog_period, brake_damping, PHYSICS_DT, torque_rate_limit, limits=self.sim.limits)
        self.counters = Counters()
        self._fresh = False
        self._touching = False  # the arm touched an obstacle at the last step

    @property
    def task(self) -> str:
        return self.sim.task

    def submit(self, effort: ArrayLike) -> str | None:
        """Hand a received command to the robot side; None if accepted, else the reason it was rejected."""
        reason = self.robot.submit(effort, self.sim.time)
        if reason is None:
            self._fresh = True
        return reason

    def step(self, count_held_as_late: bool = True) -> list[Event]:
        """One 1 ms physics step with what the robot side makes of the latest command."""
        if count_held_as_late and not self._fresh and not self.robot.braking:
            self.counters.commands_late += 1
        self._fresh = False
        tau, events = self.robot.torque(self.sim.time, self.sim.qd)
        faulted = self.sim.fault is not None
        self.sim.step(tau)
        self.counters.steps += 1
        if not faulted and self.sim.fault is not None:
            self.robot.latch_brake()
            self.counters.physics_faults += 1
            events.append(Event("sim_unstable", f"{self.sim.fault.describe()}; the last good state is restored at "
                                f"rest and the arm braked until the next reset"))
        events += self.robot.check_joint_limits(self.sim.q)
        if self.sim.task == "obstacle":
            touching = self.sim.in_collision_with_obstacle()
            if touching and not self._touching:
                self.counters.obstacle_collisions += 1
                events.append(Event("obstacle_collision", f"the arm touches an obstacle at t = {self.sim.time:.3f} s "
                                    f"({self.counters.obstacle_collisions} so far)"))
            self._touching = touching
        return events

    @property
    def faulted(self) -> bool:
        """The episode ended in a physics fault (``sim.fault`` says which)."""
        return self.sim.fault is not None

    @property
    def touching_obstacle(self) -> bool:
        """Obstacle scene: the arm touched an obstacle at the last step."""
        return self._touching

    def reset(self, task: str = "", seed: int | None = None) -> Episode:
        """New episode; an empty ``task`` keeps the current one (a new task rebuilds the scene)."""
        if task and task != self.sim.task:
            # Build first: a bad task raises here and leaves the running scene untouched.
            new = PandaSim(task, 0 if seed is None else seed, profile=self.profile,
                           n_obstacles=self.n_obstacles, mujoco_timestep=self.mujoco_timestep,
                           robot_model=self.robot_model, obstacle_layout=self.obstacle_layout,
                           obstacle_shapes=self.obstacle_shapes)
            self.sim.close()
            self.sim = new
            episode = new.episode
        else:
            episode = self.sim.reset(seed)
        self.robot.reset()
        self._fresh = False
        self._touching = False
        return episode

    def joint_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What the robot reports: measured q, qd, link-side torque."""
        return self.sim.q, self.sim.qd, self.sim.tau_measured
