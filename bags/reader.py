"""Typed, numpy access to the graph's bags: joint states, policy actions, controller state, episodes.

Usage::

    from bags.reader import BagReader
    with BagReader("bags/run") as bag:       # repairs a killed recording first (bags.recovery)
        js = bag.joint_states()             # .t (s, header stamps), .q, .qd, .effort (N, 7)
        for ep in bag.episodes():           # split at /sim/events "reset"
            ep.actions.data, ep.controller.ecv, ep.goal ...

Times: ``t`` arrays are the messages' header stamps (the robot's clock: sim
time in simulation), ``bag_t`` the recorder's receive times; both in seconds.
The sim restarts its clock at every reset, so episodes are cut on receive
time and then read on header time.

Every failure is a :class:`BagError` naming what is missing: a topic
(:class:`MissingTopicError`), an action space other than claimed
(:class:`ActionSpaceMismatchError`), or data that stops too early
(:class:`TruncatedBagError`).
"""
from __future__ import annotations


import logging
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.rosbag2 import Reader
from rosbags.rosbag2.errors import ReaderError

from bags.recovery import RecoveryError, needs_recovery, recover
from bags.typestore import typestore
from panda_common import panda_limits, topics
from panda_common.messages import stamp_s
from panda_common.sim_clock import PHYSICS_HZ, boundary

log = logging.getLogger(__name__)


class BagError(RuntimeError):
    """A bag cannot be used for what was asked; the message says what is missing."""


class MissingTopicError(BagError):
    pass


class ActionSpaceMismatchError(BagError):
    pass


class TruncatedBagError(BagError):
    pass


def _stamp(header: Any) -> float:
    return stamp_s(header.stamp)


DROPPED_LAST_ACTION = "dropped the last policy action: the graph stopped before the controller applied it"


@dataclass
class JointStates:
    t: np.ndarray  # (N,) s, header stamps
    bag_t: np.ndarray  # (N,) s, receive times
    q: np.ndarray  # (N, 7) rad
    qd: np.ndarray  # (N, 7) rad/s
    effort: np.ndarray  # (N, 7) N m

    def __len__(self) -> int:
        return len(self.t)

    def select(self, mask: np.ndarray) -> JointStates:
        return JointStates(self.t[mask], self.bag_t[mask], self.q[mask], self.qd[mask], self.effort[mask])


@dataclass
class Actions:
    t: np.ndarray
    bag_t: np.ndarray
    data: np.ndarray  # (N, dim), normalized to [-1, 1]
    seq: np.ndarray
    action_space: list[str]

    def __len__(self) -> int:
        return len(self.t)

    def select(self, mask: np.ndarray) -> Actions:
        return Actions(self.t[mask], self.bag_t[mask], self.data[mask], self.seq[mask],
                       [s for s, m in zip(self.action_space, mask) if m])


@dataclass
class ControllerStates:
    t: np.ndarray
    bag_t: np.ndarray
    action_space: list[str]
    ecv: np.ndarray  # (N,) bool, of the latest policy step
    nte: np.ndarray  # (N,) float, of the latest completed policy step (NaN before one / for JT)
    q_desired: np.ndarray
    qd_desired: np.ndarray
    effort: np.ndarray
    safety_layer_enabled: np.ndarray  # (N,) bool
    holding: np.ndarray  # (N,) bool

    def __len__(self) -> int:
        return len(self.t)

    def select(self, mask: np.ndarray) -> ControllerStates:
        return ControllerStates(self.t[mask], self.bag_t[mask],
                                [s for s, m in zip(self.action_space, mask) if m], self.ecv[mask],
                                self.nte[mask], self.q_desired[mask], self.qd_desired[mask],
                                self.effort[mask], self.safety_layer_enabled[mask], self.holding[mask])


@dataclass
class Positions:
    t: np.ndarray
    bag_t: np.ndarray
    xyz: np.ndarray  # (N, 3) m, world frame

    def __len__(self) -> int:
        return len(self.t)

    def select(self, mask: np.ndarray) -> Positions:
        return Positions(self.t[mask], self.bag_t[mask], self.xyz[mask])


@dataclass
class Episode:
    """One episode of a bag: what happened between two resets of the robot."""
    index: int
    task: str | None
    seed: int | None
    profile: str | None
    goal: np.ndarray | None  # (3,) m, last /goal of the episode
    joint_states: JointStates
    actions: Actions
    controller: ControllerStates | None
    ee: Positions | None  # /sim/ground_truth/ee_pose
    box: Positions | None  # /sim/ground_truth/object_pose
    notes: list[str] = field(default_factory=list)
    faults: list[str] = field(default_factory=list)  # /sim/events sim_unstable: the episode ended in a physics fault

    def first_steps(self, steps: int, policy_hz: int) -> Episode:
        """The episode cut after ``steps`` policy steps from its first action, as training's episode
        ends: the actions stamped before the end of step ``steps - 1`` on the sim-time grid
        (:func:`panda_common.sim_clock.boundary`), and every state up to that end.

        A graph run goes on for a moment of wall time after its horizon (the recorder takes the last
        messages), and how much sim time that is depends on the machine's load: measured on the
        recording's own last state, ACC would reward a slow machine with extra pushing time."""
        if not len(self.actions):
            return self
        start_ms = round(float(self.actions.t[0]) * PHYSICS_HZ)
        t_end = (start_ms + boundary(steps, policy_hz)) / PHYSICS_HZ

        def upto(stream: JointStates | ControllerStates | Positions | None):
            return None if stream is None else stream.select(stream.t <= t_end + 1e-9)

        actions = self.actions.select(self.actions.t < t_end - 1e-9)
        # An action the graph never applied lay after the recorded ones: beyond the cut, if any were cut.
        notes = [n for n in self.notes if n != DROPPED_LAST_ACTION or len(actions) == len(self.actions)]
        return replace(self, joint_states=upto(self.joint_states), actions=actions, notes=notes,
                       controller=upto(self.controller), ee=upto(self.ee), box=upto(self.box))


class BagReader:
    """Read one rosbag2 directory (mcap or sqlite3) through the shared typestore."""

    def __init__(self, path: Path | str, repair: bool = True) -> None:
        self.path = Path(path)
        if not self.path.exists():
            raise BagError(f"bag {self.path} does not exist")
        self.recovered = None
        try:
            if needs_recovery(self.path):
                if not repair:
                    raise TruncatedBagError(f"bag {self.path} was not closed (recorder killed?); "
                                            f"repair it with bags.recovery.recover")
                self.recovered = recover(self.path)
                log.warning(self.recovered.describe())
        except RecoveryError as exc:
            raise TruncatedBagError(f"bag {self.path} is unreadable: {exc}") from exc
        self._store = typestore()
        self._reader = Reader(self.path)
        try:
            self._reader.open()
        except ReaderError as exc:
            raise TruncatedBagError(f"bag {self.path} is unreadable: {exc}") from exc
        self._cache: dict[str, list] = {}

    def close(self) -> None:
        self._reader.close()

    def __enter__(self) -> BagReader:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- raw access --------------------------------------------------------------
    @property
    def topics(self) -> dict[str, tuple[str, int]]:
        """topic -> (type, message count)."""
        out: dict[str, tuple[str, int]] = {}
        for c in self._reader.connections:
            _, n = out.get(c.topic, (c.msgtype, 0))
            out[c.topic] = (c.msgtype, n + c.msgcount)
        return out

    def message_count(self, topic: str) -> int:
        return self.topics.get(topic, ("", 0))[1]

    def require(self, *names: str) -> None:
        missing = [n for n in names if self.message_count(n) == 0]
        if missing:
            have = ", ".join(sorted(self.topics)) or "none"
            raise MissingTopicError(f"bag {self.path} has no messages on {', '.join(missing)} "
                                    f"(topics in the bag: {have})")

    def messages(self, topic: str) -> list[tuple[float, object]]:
        """(receive time s, deserialized message) of one topic, in receive order."""
        if topic not in self._cache:
            conns = [c for c in self._reader.connections if c.topic == topic]
            out = []
            if conns:
                try:
                    for conn, ts, raw in self._reader.messages(connections=conns):
                        out.append((ts * 1e-9, self._store.deserialize_cdr(raw, conn.msgtype)))
                except (ReaderError, ValueError, IndexError, AssertionError) as exc:
                    raise TruncatedBagError(f"bag {self.path}: {topic} cannot be read "
                                            f"past message {len(out)}: {exc}") from exc
            self._cache[topic] = out
        return self._cache[topic]

    # --- typed topics ------------------------------------------------------------
    def joint_names(self) -> tuple[str, ...]:
        """The joint names of the first recorded joint state (empty if it has none)."""
        msgs = self.messages(topics.JOINT_STATES.name)
        return tuple(msgs[0][1].name) if msgs else ()

    def joint_states(self) -> JointStates:
        msgs = self.messages(topics.JOINT_STATES.name)
        n = panda_limits.N_JOINTS
        bad = [i for i, (_, m) in enumerate(msgs) if len(m.position) < n or len(m.velocity) < n]
        if bad:
            raise BagError(f"{topics.JOINT_STATES.name}: message {bad[0]} has fewer than {n} "
                           f"positions/velocities")

        def arr(attr: str) -> np.ndarray:
            rows = [np.asarray(getattr(m, attr), dtype=float)[:n] if len(getattr(m, attr)) >= n
                    else np.full(n, np.nan) for _, m in msgs]
            return np.array(rows).reshape(-1, n)
        return JointStates(np.array([_stamp(m.header) for _, m in msgs]),
                           np.array([t for t, _ in msgs]), arr("position"), arr("velocity"), arr("effort"))

    def actions(self) -> Actions:
        msgs = self.messages(topics.POLICY_ACTION.name)
        dims = {len(m.data) for _, m in msgs}
        if len(dims) > 1:
            raise BagError(f"{topics.POLICY_ACTION.name} mixes action dimensions {sorted(dims)}")
        dim = dims.pop() if dims else 0
        return Actions(np.array([_stamp(m.header) for _, m in msgs]), np.array([t for t, _ in msgs]),
                       np.array([np.asarray(m.data, dtype=float) for _, m in msgs]).reshape(-1, dim),
                       np.array([m.seq for _, m in msgs], dtype=np.int64),
                       [m.action_space for _, m in msgs])

    def controller_states(self) -> ControllerStates:
        msgs = self.messages(topics.CONTROLLER_STATE.name)
        n = panda_limits.N_JOINTS

        def arr(attr: str) -> np.ndarray:
            return np.array([np.resize(np.asarray(getattr(m, attr), dtype=float), n) for _, m in msgs]
                            ).reshape(-1, n)
        return ControllerStates(
            np.array([_stamp(m.header) for _, m in msgs]), np.array([t for t, _ in msgs]),
            [m.action_space for _, m in msgs], np.array([bool(m.ecv) for _, m in msgs], dtype=bool),
            np.array([m.nte for _, m in msgs], dtype=float), arr("q_desired"), arr("qd_desired"),
            arr("effort"), np.array([bool(m.safety_layer_enabled) for _, m in msgs], dtype=bool),
            np.array([bool(m.holding) for _, m in msgs], dtype=bool))

    def positions(self, topic: str) -> Positions:
        msgs = self.messages(topic)

        def xyz(m: Any) -> list[float]:
            p = m.pose.position if hasattr(m, "pose") else m.point
            return [p.x, p.y, p.z]
        return Positions(np.array([_stamp(m.header) for _, m in msgs]), np.array([t for t, _ in msgs]),
                         np.array([xyz(m) for _, m in msgs], dtype=float).reshape(-1, 3))

    # --- episodes ----------------------------------------------------------------
    def episodes(self) -> list[Episode]:
        """The bag cut at every /sim/events "reset" (the whole bag if it records none)."""
        self.require(topics.JOINT_STATES.name, topics.POLICY_ACTION.name)
        js, actions = self.joint_states(), self.actions()
        controller = (self.controller_states() if self.message_count(topics.CONTROLLER_STATE.name)
                      else None)
        ee = self.positions(topics.GT_EE_POSE.name) if self.message_count(topics.GT_EE_POSE.name) else None
        box = (self.positions(topics.GT_OBJECT_POSE.name)
               if self.message_count(topics.GT_OBJECT_POSE.name) else None)
        goals = self.positions(topics.GOAL.name) if self.message_count(topics.GOAL.name) else None
        events = self.messages(topics.EPISODE_EVENTS.name)
        resets = [(t, m) for t, m in events if m.event == "reset"]
        unstable = [(t, m.detail) for t, m in events if m.event == "sim_unstable"]
        statuses = self.messages(topics.BRIDGE_STATUS.name)
        profile = statuses[-1][1].profile if statuses else None
        status_task = statuses[-1][1].task if statuses else None

        bounds = [t for t, _ in resets] or [-np.inf]
        if len(js) and js.bag_t[0] < bounds[0]:
            bounds = [-np.inf] + bounds  # data before the first recorded reset: its own episode
            resets = [(None, None)] + resets
        bounds.append(np.inf)
        episodes = []
        for k in range(len(bounds) - 1):
            lo, hi = bounds[k], bounds[k + 1]
            in_window = lambda s: (s.bag_t >= lo) & (s.bag_t < hi)  # noqa: E731
            ep_js = js.select(in_window(js))
            notes: list[str] = []
            if len(ep_js) == 0:
                continue
            # States of the previous episode that arrived after the reset: the clock jumps back after them.
            back = np.flatnonzero(np.diff(ep_js.t) < 0)
            if back.size:
                notes.append(f"dropped {back[-1] + 1} joint states of the previous episode")
                ep_js = ep_js.select(np.arange(len(ep_js)) > back[-1])
            first = ep_js.bag_t[0]
            keep = lambda s: (s.bag_t >= first) & (s.bag_t < hi) & (s.t >= ep_js.t[0])  # noqa: E731
            ep_actions = actions.select(keep(actions))
            ep_ctrl = controller.select(keep(controller)) if controller is not None else None
            if ep_ctrl is not None and len(ep_ctrl) and len(ep_actions) > 1 \
                    and ep_actions.t[-1] > ep_ctrl.t[-1] + 1e-9 >= ep_actions.t[-2]:
                # The graph stopped between the policy's last action and the controller's tick on it
                # (in lockstep both carry the same stamp): that action was never applied. More than
                # one such action is a truncated bag (check_episode).
                ep_actions = ep_actions.select(np.arange(len(ep_actions)) < len(ep_actions) - 1)
                notes.append(DROPPED_LAST_ACTION)
            ep_ee = ee.select(keep(ee)) if ee is not None else None
            ep_box = box.select(keep(box)) if box is not None else None
            goal = None
            if goals is not None:
                sel = (goals.bag_t >= lo) & (goals.bag_t < hi)
                if sel.any():
                    goal = goals.xyz[sel][-1]
            event = resets[k][1] if k < len(resets) else None  # a bag without any reset event
            task = event.task if event is not None and event.task else status_task
            seed = int(event.seed) if event is not None else None
            faults = [detail for t, detail in unstable if lo <= t < hi]
            episodes.append(Episode(len(episodes), task, seed, profile, goal, ep_js, ep_actions, ep_ctrl,
                                    ep_ee, ep_box, notes, faults))
        if not episodes:
            raise TruncatedBagError(f"bag {self.path}: no episode holds joint states")
        return episodes


def check_episode(ep: Episode, claimed_space: str, bag: Path | str = "", need_controller: bool = True,
                  policy_dt: float | None = None) -> None:
    """Raise a BagError naming what this episode lacks for the offline metrics."""
    where = f"bag {bag} episode {ep.index}"
    if len(ep.actions) == 0:
        raise MissingTopicError(f"{where}: no {topics.POLICY_ACTION.name} messages")
    if need_controller and (ep.controller is None or len(ep.controller) == 0):
        raise MissingTopicError(f"{where}: no {topics.CONTROLLER_STATE.name} messages "
                                f"(needed for ECV and NTE)")
    spaces = sorted(set(ep.actions.action_space))
    if spaces != [claimed_space]:
        raise ActionSpaceMismatchError(f"{where}: {topics.POLICY_ACTION.name} is in action space "
                                       f"{', '.join(spaces)}, not the claimed {claimed_space}")
    if need_controller:
        ctrl_spaces = sorted(set(ep.controller.action_space))
        if ctrl_spaces != [claimed_space]:
            raise ActionSpaceMismatchError(f"{where}: the controller ran {', '.join(ctrl_spaces)}, "
                                           f"not the claimed {claimed_space}")
    from controller_node.spaces import action_dim
    dim = action_dim(claimed_space)
    if ep.actions.data.shape[1] != dim:
        raise ActionSpaceMismatchError(f"{where}: actions have dimension {ep.actions.data.shape[1]}, "
                                       f"{claimed_space} has {dim}")
    t_end = ep.joint_states.t[-1]
    if ep.actions.t[-1] > t_end + 1e-9:
        raise TruncatedBagError(f"{where}: {topics.JOINT_STATES.name} ends at t = {t_end:.3f} s, before "
                                f"the last {topics.POLICY_ACTION.name} at {ep.actions.t[-1]:.3f} s "
                                f"(bag truncated?)")
    if need_controller and ep.controller.t[-1] < ep.actions.t[-1] - 1e-9:
        raise TruncatedBagError(f"{where}: {topics.CONTROLLER_STATE.name} ends at "
                                f"t = {ep.controller.t[-1]:.3f} s, before the last "
                                f"{topics.POLICY_ACTION.name} at {ep.actions.t[-1]:.3f} s (bag truncated?)")
    gaps = np.diff(ep.joint_states.t)
    if gaps.size and gaps.max() > 0.05:
        i = int(np.argmax(gaps))
        raise TruncatedBagError(f"{where}: {topics.JOINT_STATES.name} has a gap of {gaps[i]:.3f} s "
                                f"after t = {ep.joint_states.t[i]:.3f} s (messages lost)")
    if policy_dt is not None and len(ep.actions) > 2:
        period = float(np.median(np.diff(ep.actions.t)))
        if abs(period - policy_dt) > 0.25 * policy_dt:
            raise BagError(f"{where}: actions come every {period * 1e3:.1f} ms, the controller's "
                           f"policy_dt is {policy_dt * 1e3:.1f} ms")
