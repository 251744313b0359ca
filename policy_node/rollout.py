"""The simulated loop of controller and robot, one policy step (or any span of physics steps) at a time (ROS-free).

Policy step k covers physics steps ``[boundary(k, policy_hz), boundary(k + 1, policy_hz))`` and
control tick j starts at physics step ``boundary(j, control_hz)`` (:mod:`policy_node.timing`). The
action is handed to the controller (``set_action``) on the state the robot reports at the step's
first physics step. At a tick's first physics step the controller computes its torque on the
state the robot reports then, with ``dt`` = the tick's length, and the robot side
(:meth:`~sim_bridge.bridge_core.BridgeCore.submit`: validation, clamp, torque-rate limit) holds it
until the next tick; every physics step is one :meth:`~sim_bridge.bridge_core.BridgeCore.step`.

The training environments (:mod:`policy_node.envs`, :mod:`policy_node.obstacle.env`) and the bag
tools' closed loop and open-loop replay (:mod:`bags.control_loop`) all step through
:class:`ControlLoop`, so a policy is trained on the very loop its recordings are replayed on.
"""
from __future__ import annotations

from collections.abc import Callable

import numpy as np

from controller_node.action_spaces import ActionSpaceController
from policy_node.timing import boundary, check_rates
from sim_bridge.bridge_core import BridgeCore
from sim_bridge.simulation import PHYSICS_DT

# (physics step, reported q, reported qd, the tick's torque), before the torque is submitted.
TickHook = Callable[[int, np.ndarray, np.ndarray, np.ndarray], None]


class ControlLoop:
    """Control ticks and 1 ms physics steps of ``core`` driven by ``controller``, counted from :meth:`reset`.

    ``count_held_as_late``: passed to every :meth:`BridgeCore.step`; the training envs do not
    count the steps a tick's torque is held as late (a held torque is the zero-order hold, not a
    missed command), the bag tools' 1 kHz loop counts as the graph's lockstep bridge does.
    ``policy_hz`` None: no policy clock (actions come at their own stamps), only :meth:`run`.
    """

    def __init__(self, core: BridgeCore, controller: ActionSpaceController, control_hz: int,
                 policy_hz: int | None = None, count_held_as_late: bool = False) -> None:
        check_rates(control_hz if policy_hz is None else policy_hz, control_hz)
        self.core, self.controller = core, controller
        self.policy_hz = None if policy_hz is None else int(policy_hz)
        self.control_hz = int(control_hz)
        self.count_held_as_late = bool(count_held_as_late)
        self.k = 0  # policy steps since reset
        self._tick = self._next_tick = 0

    def reset(self) -> None:
        """Both clocks back to t = 0 and the controller restarted on the state the robot reports now."""
        self.k = self._tick = self._next_tick = 0
        sim = self.core.sim
        self.controller.reset(sim.q, sim.qd)

    def step(self, action: np.ndarray, stop: Callable[[], bool] | None = None) -> tuple[np.ndarray, bool]:
        """Policy step ``k``: ``action`` clipped to [-1, 1] goes to the controller, then the physics
        runs to the next policy boundary. ``stop`` is asked after every physics step; True ends the
        step there (the rest of it is not simulated). Returns the action applied and whether
        ``stop`` ended the step."""
        if self.policy_hz is None:
            raise ValueError("this loop has no policy clock (policy_hz); run physics steps with run()")
        a = np.clip(np.asarray(action, dtype=float).reshape(-1), -1.0, 1.0)
        sim = self.core.sim
        self.controller.set_action(a, sim.q, sim.qd)
        stopped = self.run(boundary(self.k, self.policy_hz), boundary(self.k + 1, self.policy_hz), stop=stop)
        self.k += 1
        return a, stopped

    def run(self, start: int, end: int, on_tick: TickHook | None = None,
            stop: Callable[[], bool] | None = None) -> bool:
        """Physics steps ``start`` .. ``end`` - 1 (since :meth:`reset`), a control tick wherever one
        starts; ``on_tick`` sees each tick's torque before the robot side does. True if ``stop`` ended them."""
        sim, core = self.core.sim, self.core
        for n in range(start, end):
            if n == self._next_tick:
                self._tick += 1
                self._next_tick = boundary(self._tick, self.control_hz)
                q, qd = sim.q, sim.qd
                tau = self.controller.torque(q, qd, (self._next_tick - n) * PHYSICS_DT)
                if on_tick is not None:
                    on_tick(n, q, qd, tau)
                core.submit(tau)
            core.step(count_held_as_late=self.count_held_as_late)
            if stop is not None and stop():
                return True
        return False
