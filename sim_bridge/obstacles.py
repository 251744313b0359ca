"""Obstacles of the ``obstacle`` scene: sampling and placing them as true obstacles.

The thesis (chapter 7) samples obstacle positions "to be true obstacles with
respect to the goal": here the first obstacle always intersects the straight
segment from the start TCP position to the goal, and further obstacles lie
near that segment, so that the straight-line reach collides and the policy
has to go around. Every reset re-samples each obstacle's kind, pose, size and
colour. Sizes follow MuJoCo's half-size convention.

Layouts of the first obstacle (``layout``):

- ``centred``: its centre within half its inner radius of the straight segment, in any direction
  across it. Every detour passes it, whichever side it takes, so the side need not be seen: a
  blind policy (the latent zeroed or another episode's) does almost as well as a seeing one
  (docs/results.md, issue 25).
- ``offset``: its centre ``OFFSET_RANGE`` (m, beyond its inner radius) off the segment, in a
  uniformly random direction across it: the straight reach still hits it (the hand reaches
  ~5 cm to either side of the TCP), the short way round is the side away from the offset, and a
  detour to the other side must be wider by twice the offset. Which side is short can only be
  read from the camera, but one detour wide enough still clears most of these obstacles
  (``policy_node.obstacle.blind`` measures what a blind policy can do: docs/results.md).
- ``offset_large``: ``offset`` with every size range doubled (spheres of 6-11 cm radius, cuboids of
  10-20 cm sides, cylinders of 4-8 cm radius): one elbow detour that clears every obstacle of
  ``offset`` also hits these when they are offset its way (docs/results.md: blind and seeing).
"""
from __future__ import annotations

import colorsys
from dataclasses import dataclass

import mujoco
import numpy as np

KINDS = ("cuboid", "sphere", "cylinder")
MAX_OBSTACLES = 3
PARK_Z = -5.0  # unused slots wait under the floor, out of sight and out of reach

# Half sizes (m): cuboid half-extents, sphere radius, cylinder radius and half-height.
CUBOID_HALF_RANGE = (0.025, 0.05)
SPHERE_RADIUS_RANGE = (0.03, 0.055)
CYLINDER_RADIUS_RANGE = (0.02, 0.04)
CYLINDER_HALF_HEIGHT_RANGE = (0.05, 0.10)
# Where along start -> goal the obstacles sit (fraction of the segment).
SEGMENT_FRACTION_RANGE = (0.3, 0.75)
START_CLEARANCE = 0.08  # m between an obstacle's bounding sphere and the start TCP (the hand is ~0.1 m wide)
GOAL_CLEARANCE = 0.04  # m between an obstacle's bounding sphere and the goal
TABLE_CLEARANCE = 0.01  # m between an obstacle's bounding sphere and the table top
LAYOUTS = ("centred", "offset", "offset_large")
SIZE_SCALE = {"centred": 1.0, "offset": 1.0, "offset_large": 2.0}  # of the size ranges (a cylinder's half-height stays)
# The offset layout: the first obstacle's surface (its inner radius) this far past the segment, so
# that the hand (fingers ~5 cm to either side of the TCP) on the straight segment still hits it.
OFFSET_RANGE = (0.0, 0.03)  # m


@dataclass
class Obstacle:
    kind: str
    position: np.ndarray  # world frame, m
    quaternion: np.ndarray  # w, x, y, z
    size: np.ndarray  # MuJoCo half sizes: (hx, hy, hz) | (r,) | (r, half_height)
    rgba: np.ndarray

    @property
    def bounding_radius(self) -> float:
        return bounding_radius(self.kind, self.size)

    def as_dict(self) -> dict:
        return {"kind": self.kind, "position": self.position.copy(), "quaternion": self.quaternion.copy(),
                "size": self.size.copy(), "rgba": self.rgba.copy(), "bounding_radius": self.bounding_radius}


def bounding_radius(kind: str, size: np.ndarray) -> float:
    if kind == "cuboid":
        return float(np.linalg.norm(size))
    if kind == "sphere":
        return float(size[0])
    return float(np.hypot(size[0], size[1]))


def _sample_size(rng: np.random.Generator, kind: str, scale: float = 1.0) -> np.ndarray:
    if kind == "cuboid":
        return scale * rng.uniform(*CUBOID_HALF_RANGE, size=3)
    if kind == "sphere":
        return np.array([scale * rng.uniform(*SPHERE_RADIUS_RANGE)])
    return np.array([scale * rng.uniform(*CYLINDER_RADIUS_RANGE), rng.uniform(*CYLINDER_HALF_HEIGHT_RANGE)])


def _sample_colour(rng: np.random.Generator) -> np.ndarray:
    r, g, b = colorsys.hsv_to_rgb(rng.uniform(), rng.uniform(0.6, 1.0), rng.uniform(0.6, 1.0))
    return np.array([r, g, b, 1.0])


def _inner_radius(kind: str, size: np.ndarray) -> float:
    """Radius of a sphere around the centre that lies inside the obstacle."""
    return float(np.min(size))


def path_frame(start: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit vectors along the straight path start → goal and the two across it (``side``, ``up``) that
    the obstacles' offsets are drawn in."""
    axis = (goal - start) / np.linalg.norm(goal - start)
    helper = np.array([0.0, 0.0, 1.0]) if abs(axis[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    side = np.cross(axis, helper)
    side /= np.linalg.norm(side)
    return axis, side, np.cross(side, axis)


def path_coordinates(position: np.ndarray, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """``position`` - ``start`` in :func:`path_frame`'s axes: (along, side, up), m."""
    axis, side, up = path_frame(start, goal)
    d = np.asarray(position, float) - start
    return np.array([d @ axis, d @ side, d @ up])


def check_shapes(shapes: tuple[str, ...] | list[str]) -> tuple[str, ...]:
    """The obstacle kinds to draw from, checked: a non-empty subset of :data:`KINDS`, in KINDS' order."""
    unknown = sorted(set(shapes) - set(KINDS))
    if unknown or not shapes:
        raise ValueError(f"obstacle shapes must be a non-empty subset of {', '.join(KINDS)}, got {list(shapes)}")
    return tuple(k for k in KINDS if k in shapes)


def sample_obstacles(rng: np.random.Generator, start: np.ndarray, goal: np.ndarray, n: int,
                     max_tries: int = 500, layout: str = "centred",
                     shapes: tuple[str, ...] = KINDS) -> list[Obstacle] | None:
    """n obstacles between ``start`` and ``goal``, or None if none fit (the caller samples again).
    ``layout``: where the first one sits across the segment (module docstring); ``shapes``: the kinds
    drawn from (all three: the same draws as ever; a subset: chapter 7's unseen-shape test)."""
    if layout not in LAYOUTS:
        raise ValueError(f"layout must be one of {', '.join(LAYOUTS)}, got {layout!r}")
    shapes = check_shapes(shapes)
    axis, side, up = path_frame(start, goal)
    length = float(np.linalg.norm(goal - start))
    placed: list[Obstacle] = []
    for _ in range(max_tries):
        if len(placed) == n:
            return placed
        kind = shapes[rng.integers(len(shapes))]
        size = _sample_size(rng, kind, SIZE_SCALE[layout])
        rb = bounding_radius(kind, size)
        t = rng.uniform(*SEGMENT_FRACTION_RANGE)
        # The first obstacle blocks the straight line (where, by the layout); the others sit near
        # the path, blocking the obvious detours.
        if placed:
            distance = rng.uniform(0, 1.5 * rb)
        elif layout == "centred":
            distance = rng.uniform(0, 0.5 * _inner_radius(kind, size))
        else:
            distance = _inner_radius(kind, size) + rng.uniform(*OFFSET_RANGE)
        angle = rng.uniform(0, 2 * np.pi)
        offset = distance * (np.cos(angle) * side + np.sin(angle) * up)
        centre = start + t * length * axis + offset
        if (np.linalg.norm(centre - start) < rb + START_CLEARANCE
                or np.linalg.norm(centre - goal) < rb + GOAL_CLEARANCE
                or centre[2] - rb < TABLE_CLEARANCE
                or any(np.linalg.norm(centre - o.position) < rb + o.bounding_radius for o in placed)):
            continue
        yaw = rng.uniform(-np.pi, np.pi) if kind == "cuboid" else 0.0
        quaternion = np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])
        placed.append(Obstacle(kind, centre, quaternion, size, _sample_colour(rng)))
    return placed if len(placed) == n else None


class ObstacleSlots:
    """The obstacle bodies of a compiled ``obstacle`` scene: one mocap body per slot and kind."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        self.geoms: dict[tuple[int, str], int] = {}
        self.mocap: dict[tuple[int, str], int] = {}
        self.materials: dict[tuple[int, str], int] = {}
        for slot in range(MAX_OBSTACLES):
            for kind in KINDS:
                name = f"obstacle{slot}_{kind}"
                self.geoms[slot, kind] = model.geom(name).id
                self.mocap[slot, kind] = int(model.body_mocapid[model.body(name).id])
                self.materials[slot, kind] = int(model.geom_matid[model.geom(name).id])
        self.geom_ids = frozenset(self.geoms.values())
        self.active: list[tuple[int, str]] = []

    def place(self, data: mujoco.MjData, obstacles: list[Obstacle]) -> None:
        if len(obstacles) > MAX_OBSTACLES:
            raise ValueError(f"at most {MAX_OBSTACLES} obstacles, got {len(obstacles)}")
        m = self.model
        for i, key in enumerate(self.geoms):
            data.mocap_pos[self.mocap[key]] = [0.3 * i, 0.0, PARK_Z]
            data.mocap_quat[self.mocap[key]] = [1.0, 0.0, 0.0, 0.0]
        self.active = []
        for slot, obstacle in enumerate(obstacles):
            key = (slot, obstacle.kind)
            geom = self.geoms[key]
            size = np.zeros(3)
            size[:len(obstacle.size)] = obstacle.size
            m.geom_size[geom] = size
            # Collision culling reads these, so they must follow the new size.
            m.geom_rbound[geom] = obstacle.bounding_radius
            half = {"cuboid": size, "sphere": np.full(3, size[0]),
                    "cylinder": np.array([size[0], size[0], size[1]])}[obstacle.kind]
            m.geom_aabb[geom] = [0.0, 0.0, 0.0, *half]
            m.mat_rgba[self.materials[key]] = obstacle.rgba
            data.mocap_pos[self.mocap[key]] = obstacle.position
            data.mocap_quat[self.mocap[key]] = obstacle.quaternion
            self.active.append(key)

    def active_geoms(self) -> list[int]:
        return [self.geoms[key] for key in self.active]
