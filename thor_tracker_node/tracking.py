"""The tracker node's ROS-free core: configuration, THOR on a base tracker, lost-track logic, 3-D estimate.

The back-projection uses the sim bridge's camera model
(:func:`sim_bridge.camera.camera_model`: K and the OpenCV-frame pose of the
scene camera, fixed in the world) for whatever image size arrives. Its pixel
coordinates put pixel centres at integers; tracker boxes use OTB's continuous
coordinates (pixel i covers [i, i + 1)), hence the half-pixel shift. The
plane height is the box's half height, so the back-projected box centre is
the box centre.
"""
from __future__ import annotations

from dataclasses import dataclass, fields
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from thor_tracker_node.geometry import (PinholeCamera, box_center, box_corners, camera_from_mujoco,
                                        projected_box)
from thor_tracker_node.thor import Thor, ThorConfig

if TYPE_CHECKING:
    from sim_bridge.camera import CameraModel
    from sim_bridge.simulation import PandaSim

BASE_TRACKERS = ("siamfc", "ncc", "siamrpn")


@lru_cache(maxsize=1)
def _scene():
    from sim_bridge.scenes import compile_scene
    model = compile_scene("push")
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def scene_camera(width: int, height: int, camera: str = "scene") -> PinholeCamera:
    """The scene camera of the push scene (sim_bridge MJCF) at a given image size."""
    model, data = _scene()
    return camera_from_mujoco(model, data, camera, width, height)


def box_half_height() -> float:
    model, _ = _scene()
    return float(model.geom_size[model.geom("box").id][2])


def initial_box_from_sim(sim: PandaSim, width: int, height: int) -> np.ndarray:
    """The box a detector would report at the start: the projected corners of the sim's box."""
    center, quat = sim.box_pose()
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, quat)
    half = sim.model.geom_size[sim.model.geom("box").id]
    return projected_box(scene_camera(width, height), box_corners(center, rot.reshape(3, 3), half))


@dataclass
class TrackerSettings:
    """What the node's parameters configure (documented in config/thor_tracker.yaml)."""
    base_tracker: str = "siamfc"
    weights: str = ""
    use_thor: bool = True
    lost_threshold: float = 0.7
    plane_height: float = 0.03
    camera: str = "scene"
    k_st: int = 3
    k_lt: int = 5
    lower_bound: float = 0.7
    lower_bound_type: str = "dynamic"
    iou_threshold: float = 0.9
    tukey_alpha: float = 0.5
    masking: bool = True
    modulation: bool = True
    dilation: int = 10

    def thor_config(self) -> ThorConfig:
        names = {f.name for f in fields(ThorConfig)}
        return ThorConfig(**{k: getattr(self, k) for k in names})

    def validate(self) -> None:
        if self.base_tracker not in BASE_TRACKERS:
            raise ValueError(f"base_tracker must be one of {BASE_TRACKERS}, got {self.base_tracker!r}")
        if self.weights and not Path(self.weights).is_file():
            raise ValueError(f"weights file {self.weights!r} does not exist")
        if not 0.0 <= self.lost_threshold <= 1.0:
            raise ValueError(f"lost_threshold must be in [0, 1], got {self.lost_threshold}")
        if not np.isfinite(self.plane_height):
            raise ValueError("plane_height must be finite")
        self.thor_config().validate()


@dataclass
class Estimate:
    box: np.ndarray | None  # None when the track is lost
    score: float
    tracking: bool
    memory: str
    stm_size: int
    ltm_size: int
    gram_determinant: float
    gamma: float
    position: np.ndarray | None  # world frame (m); None when lost or the ray misses the plane


class TrackerCore:
    """One tracked object: ``start(image, box)``, then ``step(image)`` for each frame."""

    def __init__(self, settings: TrackerSettings, torch_threads: int | None = 1) -> None:
        settings.validate()
        self.settings = settings
        if torch_threads:
            import torch
            # Small convolutions on 2 shared cores: extra intra-op threads only contend.
            torch.set_num_threads(torch_threads)
        from thor_tracker_node.base_trackers import NCCTracker, SiamFCTracker, SiamRPNTracker
        if settings.base_tracker == "siamfc":
            from thor_tracker_node.siamfc_net import DEFAULT_WEIGHTS, load_embedding
            self.base = SiamFCTracker(load_embedding(Path(settings.weights or DEFAULT_WEIGHTS)))
        elif settings.base_tracker == "siamrpn":
            from thor_tracker_node.siamrpn_net import DEFAULT_RPN_WEIGHTS, load_siamrpn
            self.base = SiamRPNTracker(load_siamrpn(Path(settings.weights or DEFAULT_RPN_WEIGHTS)))
        else:
            self.base = NCCTracker()
        self.thor = Thor(self.base, settings.thor_config()) if settings.use_thor else None
        self.started = False
        self._camera = None

    def camera_for(self, width: int, height: int) -> CameraModel:
        if self._camera is None or (self._camera.width, self._camera.height) != (width, height):
            from sim_bridge.camera import camera_model
            model, data = _scene()
            self._camera = camera_model(model, data, width, height, self.settings.camera)
        return self._camera

    def back_project(self, box: np.ndarray, width: int, height: int) -> np.ndarray | None:
        """Box centre -> world point on the plane z = plane_height (None if the ray misses it)."""
        cam = self.camera_for(width, height)
        u, v = box_center(box) - 0.5  # continuous px -> pixel-centre px of CameraModel
        ray = cam.rotation @ np.linalg.solve(cam.K, np.array([u, v, 1.0]))
        if ray[2] >= 0:  # parallel to or away from the plane below the camera
            return None
        return cam.back_project_to_plane(np.array([u, v]), self.settings.plane_height)

    def start(self, image: np.ndarray, box: np.ndarray) -> None:
        box = np.asarray(box, float)
        h, w = image.shape[:2]
        if box.shape != (4,) or not np.all(np.isfinite(box)) or box[2] <= 0 or box[3] <= 0:
            raise ValueError(f"initial_box must be [x, y, w, h] with w, h > 0, got {box.tolist()}")
        cx, cy = box_center(box)
        if not (0 <= cx < w and 0 <= cy < h):
            raise ValueError(f"initial_box centre ({cx:.1f}, {cy:.1f}) lies outside the {w}x{h} image")
        (self.thor or self.base).start(image, box)
        self.started = True

    def step(self, image: np.ndarray) -> Estimate:
        if not self.started:
            raise RuntimeError("start() the tracker with an initial box first")
        if self.thor is not None:
            r = self.thor.track(image)
            box, score = r.box, r.score
            stats = (r.memory, r.stm_size, r.ltm_size, r.gram_determinant, r.gamma)
        else:
            box, score = self.base.track(image)
            stats = ("base", 0, 1, 1.0, 0.0)
        tracking = score >= self.settings.lost_threshold
        position = None
        if tracking:
            position = self.back_project(box, image.shape[1], image.shape[0])
        return Estimate(box=box if tracking else None, score=float(score), tracking=bool(tracking),
                        memory=stats[0], stm_size=stats[1], ltm_size=stats[2],
                        gram_determinant=float(stats[3]), gamma=float(stats[4]), position=position)
