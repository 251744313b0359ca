"""RMPflow (Cheng et al. 2018; thesis section 7.2): an RMP tree over the Panda's joint space.

An RMP in natural form is a pair (f, M) on some manifold: a desired force f and a
Riemannian metric M (f = M a for the desired acceleration a). The tree's root is the
joint space (q, qd). Every other node is reached from its parent by a task map psi with
Jacobian J; leaves carry RMPs. One evaluation is the RMP-algebra of the thesis:

* pushforward: (x, xd) = (psi(x_parent), J xd_parent) down to every node,
* pullback:    f_parent = sum_i J_i^T (f_i - M_i Jdot_i xd_parent),
               M_parent = sum_i J_i^T M_i J_i,
* resolve:     qdd = M_root^+ f_root.

The three leaves of chapter 7 / appendix B.2.1, built from geometric dynamical systems
(GDS, Eq. 7.1/7.2; Phi the potential, B the damping, G the metric):

* :class:`GoalAttractorRMP` on the TCP-to-goal displacement d (Eq. 7.3): G = I, grad Phi =
  gain * d, B = damping * I, so M = I and f = -gain d - damping d_dot. The thesis writes
  gain 1 in its (unstated) units and damping "close to zero"; both are parameters here.
* the same class on the joint displacement d_q = q - q_g (Eq. 7.4), the reactive RMP whose
  target the learned policy sets,
* :class:`JointLimitRMP` (B.2.1): G = diag(b_i(q_i, qd_i)), Phi = 0, B = damping * I; the
  curvature terms of the GDS make its metric and force, see the class (which adds a small
  barrier potential: with Phi = 0 exactly, slow joints crossed their limits).

Jacobians and Jdot qd come from Pinocchio on the one Panda model
(``panda_common.panda_model.PandaKinematics().model``), with a private data buffer.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

import pinocchio as pin

from panda_common import panda_limits
from panda_common.arrays import clip
from panda_common.panda_model import TCP_FRAME, PandaKinematics


@dataclass
class NodeState:
    """A node's coordinates after pushforward, with the map from its parent."""
    x: np.ndarray
    xd: np.ndarray
    J: np.ndarray  # d psi / d x_parent
    Jdot_xd: np.ndarray  # Jdot xd_parent: the acceleration of x at zero parent acceleration


class TaskMap(Protocol):
    def __call__(self, x: np.ndarray, xd: np.ndarray) -> NodeState: ...


class LeafRMP(Protocol):
    def __call__(self, x: np.ndarray, xd: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...


@dataclass
class RMPNode:
    """One node of the tree: reached by ``task_map`` from its parent; a leaf carries ``rmp``."""
    name: str
    task_map: TaskMap | None = None  # None only for the root
    rmp: LeafRMP | None = None
    children: list[RMPNode] = field(default_factory=list)
    state: NodeState | None = None
    f: np.ndarray | None = None  # natural-form RMP of this node after pullback
    M: np.ndarray | None = None

    def add(self, child: RMPNode) -> RMPNode:
        self.children.append(child)
        return child

    def pushforward(self) -> None:
        """Propagate this node's (x, xd) to every descendant."""
        for child in self.children:
            child.state = child.task_map(self.state.x, self.state.xd)
            child.pushforward()

    def pullback(self) -> None:
        """(f, M) of this node: its own RMP plus every child's pulled back (f = sum J^T (f_i - M_i Jdot xd))."""
        n = self.state.x.size
        f, M = np.zeros(n), np.zeros((n, n))
        if self.rmp is not None:
            f_own, M_own = self.rmp(self.state.x, self.state.xd)
            f, M = f + f_own, M + M_own
        for child in self.children:
            child.pullback()
            J = child.state.J
            f += J.T @ (child.f - child.M @ child.state.Jdot_xd)
            M += J.T @ child.M @ J
        self.f, self.M = f, M


class RMPTree:
    """The tree with the joint space at its root; :meth:`acceleration` runs the RMP-algebra."""

    def __init__(self, n: int = panda_limits.N_JOINTS, rcond: float = 1e-10) -> None:
        self.root = RMPNode("joint_space")
        self.n = n
        self.rcond = rcond

    def add(self, node: RMPNode, parent: RMPNode | None = None) -> RMPNode:
        return (parent or self.root).add(node)

    def leaves(self) -> list[RMPNode]:
        out, stack = [], [self.root]
        while stack:
            node = stack.pop()
            if node.rmp is not None:
                out.append(node)
            stack.extend(node.children)
        return out

    def pushforward(self, q: np.ndarray, qd: np.ndarray) -> None:
        self.root.state = NodeState(np.asarray(q, float), np.asarray(qd, float), np.eye(self.n), np.zeros(self.n))
        self.root.pushforward()

    def pullback(self) -> tuple[np.ndarray, np.ndarray]:
        self.root.pullback()
        return self.root.f, self.root.M

    def resolve(self) -> np.ndarray:
        """qdd = M^+ f at the root (pseudo-inverse: a tree may leave directions without metric)."""
        return np.linalg.pinv(self.root.M, rcond=self.rcond, hermitian=True) @ self.root.f

    def acceleration(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Desired joint acceleration (rad/s^2) of the whole tree at (q, qd)."""
        self.pushforward(q, qd)
        self.pullback()
        return self.resolve()


# --- task maps ------------------------------------------------------------------------
class TCPDisplacement:
    """psi(q) = p_tcp(q) - x_goal (world frame, m): forward kinematics, linear Jacobian and Jdot qd."""

    def __init__(self, goal: np.ndarray, frame: str = TCP_FRAME) -> None:
        kin = PandaKinematics(frame)
        self.model, self.frame_id = kin.model, kin.frame_id
        self.data = self.model.createData()
        self.goal = np.asarray(goal, float).reshape(3).copy()
        self._zero = np.zeros(self.model.nv)

    def __call__(self, q: np.ndarray, qd: np.ndarray) -> NodeState:
        model, data, fid = self.model, self.data, self.frame_id
        frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        pin.forwardKinematics(model, data, q, qd, self._zero)
        pin.updateFramePlacement(model, data, fid)
        x = data.oMf[fid].translation - self.goal
        # Classical (not spatial) acceleration at qdd = 0 is exactly Jdot qd of the position.
        jdot_qd = pin.getFrameClassicalAcceleration(model, data, fid, frame).linear.copy()
        pin.computeJointJacobians(model, data, q)
        J = pin.getFrameJacobian(model, data, fid, frame)[:3].copy()
        return NodeState(x.copy(), J @ qd, J, jdot_qd)


class JointDisplacement:
    """psi(q) = q - q_goal (rad): the reactive RMP's manifold; identity Jacobian."""

    def __init__(self, q_goal: np.ndarray) -> None:
        self.q_goal = np.asarray(q_goal, float).reshape(-1).copy()

    def __call__(self, q: np.ndarray, qd: np.ndarray) -> NodeState:
        n = q.size
        return NodeState(q - self.q_goal, qd.copy(), np.eye(n), np.zeros(n))


def identity_map(q: np.ndarray, qd: np.ndarray) -> NodeState:
    n = q.size
    return NodeState(q.copy(), qd.copy(), np.eye(n), np.zeros(n))


# --- leaf RMPs --------------------------------------------------------------------------
@dataclass
class GoalAttractorRMP:
    """Eqs. 7.3/7.4: identity metric, f = -gain d - damping d_dot (natural form = canonical form)."""
    gain: float = 1.0
    damping: float = 0.1

    def __call__(self, d: np.ndarray, dd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return -self.gain * d - self.damping * dd, np.eye(d.size)


@dataclass
class JointLimitRMP:
    """Appendix B.2.1: G = diag(b_i), Phi = 0, B = damping I, on the joint coordinates.

    b = h^-2 with h = s (a_u d + 1 - a_u) + (1 - s)(a_l d + 1 - a_l), s = (q - l) / (u - l),
    d = 4 s (1 - s), a_u = 1 - exp(-qd_+^2 / 2 sigma^2), a_l = 1 - exp(-qd_-^2 / 2 sigma^2):
    b = 1 away from the limits or when moving away from them, b -> inf at a limit when heading
    into it. With G diagonal and b_i depending on (q_i, qd_i) only, the GDS curvature terms are
    per joint: M_ii = b + 1/2 qd db/dqd (Xi_G) and xi_G = 1/2 db/dq qd^2, so
    f = -1/2 db/dq qd^2 - damping qd; the curvature force pushes away from a limit being
    approached. h is kept >= h_min so that b stays finite at (or past) a limit.

    ``barrier`` (kappa) adds Phi = kappa sum_i (1/s_i + 1/(1 - s_i)) where the thesis has
    Phi = 0. With Phi = 0 nothing resists a joint that a leaf pulls into its limit slowly
    (below sigma, a_u ~ 0 and b ~ 1): integrating the tree alone towards goals outside the
    workspace, joints crossed their limits by 0.03 to 0.38 rad (test_rmp_flow). kappa = 0
    is the thesis's RMP; the default 1e-3 is negligible mid-range (|grad Phi| < 0.01 for
    0.2 < s < 0.8) and unbounded at the limits.
    """
    lower: np.ndarray = field(default_factory=lambda: panda_limits.Q_MIN.copy())
    upper: np.ndarray = field(default_factory=lambda: panda_limits.Q_MAX.copy())
    sigma: float = 0.5  # rad/s
    damping: float = 0.1
    h_min: float = 1e-3
    barrier: float = 1e-3
    s_margin: float = 1e-4  # the barrier's s is kept inside [s_margin, 1 - s_margin]

    def terms(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """b, db/dq, db/dqd per joint."""
        span = self.upper - self.lower
        s = (q - self.lower) / span
        d = 4.0 * s * (1.0 - s)
        two_s2 = 2.0 * self.sigma ** 2
        qd_up, qd_lo = np.maximum(qd, 0.0), np.minimum(qd, 0.0)
        e_u, e_l = np.exp(-qd_up ** 2 / two_s2), np.exp(-qd_lo ** 2 / two_s2)
        a_u, a_l = 1.0 - e_u, 1.0 - e_l
        h = s * (a_u * d + 1.0 - a_u) + (1.0 - s) * (a_l * d + 1.0 - a_l)
        dh_ds = (a_u * d + 1.0 - a_u) - (a_l * d + 1.0 - a_l) + (s * a_u + (1.0 - s) * a_l) * 4.0 * (1.0 - 2.0 * s)
        dh_dqd = s * (d - 1.0) * (qd_up / self.sigma ** 2) * e_u + (1.0 - s) * (d - 1.0) * (qd_lo / self.sigma ** 2) * e_l
        clamped = h < self.h_min
        h = np.maximum(h, self.h_min)
        db_dh = -2.0 * h ** -3
        db_dq = np.where(clamped, 0.0, db_dh * dh_ds / span)
        db_dqd = np.where(clamped, 0.0, db_dh * dh_dqd)
        return h ** -2, db_dq, db_dqd

    def __call__(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        b, db_dq, db_dqd = self.terms(q, qd)
        metric = b + 0.5 * qd * db_dqd
        force = -0.5 * db_dq * qd ** 2 - self.damping * qd - self.potential_gradient(q)
        return force, np.diag(metric)

    def potential_gradient(self, q: np.ndarray) -> np.ndarray:
        span = self.upper - self.lower
        s = clip((q - self.lower) / span, self.s_margin, 1.0 - self.s_margin)
        return self.barrier * (-1.0 / s ** 2 + 1.0 / (1.0 - s) ** 2) / span


# --- the chapter-7 tree -------------------------------------------------------------------
@dataclass(frozen=True)
class RMPGains:
    """Gains of the three leaves (SI: the TCP leaf in m, the joint leaves in rad)."""
    goal_gain: float = 1.0  # 1/s^2 (Eq. 7.3: grad Phi = d)
    goal_damping: float = 0.1  # 1/s
    reactive_gain: float = 1.0  # 1/s^2 (Eq. 7.4)
    reactive_damping: float = 0.1  # 1/s
    limit_damping: float = 0.1  # 1/s
    limit_sigma: float = 0.5  # rad/s
    limit_barrier: float = 1e-3  # 0 = the thesis's Phi = 0


class ObstacleAvoidanceRMPflow:
    """Figure 7.2's tree: root = joint space; l1 the reactive RMP on q - q_g, l2 the goal
    attractor on p_tcp - x_g (absent when ``baseline=False``: vanilla learning), l3 joint limits."""

    def __init__(self, goal: np.ndarray, gains: RMPGains = RMPGains(), baseline: bool = True) -> None:
        self.gains = gains
        self.tree = RMPTree()
        self.joint_target = JointDisplacement(np.zeros(panda_limits.N_JOINTS))
        self.reactive = self.tree.add(RMPNode(
            "reactive", self.joint_target, GoalAttractorRMP(gains.reactive_gain, gains.reactive_damping)))
        self.tcp = TCPDisplacement(goal)
        self.baseline = None
        if baseline:
            self.baseline = self.tree.add(RMPNode(
                "goal_attractor", self.tcp, GoalAttractorRMP(gains.goal_gain, gains.goal_damping)))
        self.limits = self.tree.add(RMPNode(
            "joint_limits", identity_map, JointLimitRMP(sigma=gains.limit_sigma, damping=gains.limit_damping,
                                           barrier=gains.limit_barrier)))

    @property
    def goal(self) -> np.ndarray:
        return self.tcp.goal.copy()

    def set_goal(self, goal: np.ndarray) -> None:
        goal = np.asarray(goal, float).reshape(-1)
        if goal.size != 3 or not np.all(np.isfinite(goal)):
            raise ValueError(f"the RMP goal needs 3 finite coordinates (m), got {goal.tolist()}")
        self.tcp.goal = goal.copy()

    def set_joint_target(self, q_goal: np.ndarray) -> None:
        self.joint_target.q_goal = np.asarray(q_goal, float).reshape(-1).copy()

    def acceleration(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return self.tree.acceleration(q, qd)
