"""The rclpy node class of thor_tracker (entry point and --help: node.py)."""
from __future__ import annotations

import time
import dataclasses
from collections.abc import Iterable

import numpy as np
from geometry_msgs.msg import PointStamped
from rclpy.node import Node
from sensor_msgs.msg import Image

from msg_defs.msg import TrackedObject
from panda_common import topics
from panda_common.messages import image_to_rgb
from panda_common.parameters import schema_for
from thor_tracker_node.tracking import TrackerCore, TrackerSettings

SCHEMA = schema_for("thor_tracker")

def parse_box(value: Iterable[float]) -> np.ndarray | None:
    """initial_box parameter -> box, None for 'not given' (all zeros); ValueError when malformed."""
    box = np.asarray(list(value), float)
    if box.shape != (4,) or not np.all(np.isfinite(box)):
        raise ValueError(f"initial_box must be 4 numbers [x, y, w, h], got {list(value)}")
    if np.all(box == 0):
        return None
    if box[2] <= 0 or box[3] <= 0:
        raise ValueError(f"initial_box width and height must be > 0, got {box.tolist()}")
    return box


class ThorTrackerNode(Node):
    def __init__(self) -> None:
        super().__init__("thor_tracker")
        values = dataclasses.asdict(SCHEMA.declare(self, appliers={"initial_box": self._set_initial_box}))
        self._pending_box = parse_box(values.pop("initial_box"))
        settings = TrackerSettings(**values)
        settings.validate()  # ValueError -> node.py reports it and exits
        self.core = TrackerCore(settings)
        self.pub_object = self.create_publisher(TrackedObject, topics.TRACKED_OBJECT.name,
                                                topics.qos_for(topics.TRACKED_OBJECT))
        self.pub_position = self.create_publisher(PointStamped, topics.OBJECT_POSITION.name,
                                                  topics.qos_for(topics.OBJECT_POSITION))
        self.create_subscription(Image, topics.CAMERA_IMAGE.name, self._on_image,
                                 topics.qos_for(topics.CAMERA_IMAGE))
        self.frames = 0
        self.rejected = 0
        self._window_start = time.monotonic()
        self._window_frames = 0
        self._window_busy = 0.0
        base = settings.base_tracker + (" + THOR " + settings.lower_bound_type if settings.use_thor else "")
        self.get_logger().info(f"tracking with {base}; "
                               + ("initial box " + str(self._pending_box.tolist())
                                  if self._pending_box is not None else "waiting for initial_box"))

    def _set_initial_box(self, value: Iterable[float]) -> None:
        """A new initial_box at run time (checked by the schema): the next image restarts the track."""
        box = parse_box(value)
        self._pending_box = box
        if box is not None:
            self.get_logger().info(f"new initial box {box.tolist()}: restarting the track")

    def _on_image(self, msg: Image) -> None:
        t0 = time.perf_counter()
        try:
            image = image_to_rgb(msg)
        except ValueError as err:
            self.rejected += 1
            self.get_logger().error(f"image rejected: {err}", throttle_duration_sec=2.0)
            return
        if self._pending_box is not None:
            box, self._pending_box = self._pending_box, None
            try:
                self.core.start(image, box)
            except ValueError as err:
                self.get_logger().error(f"cannot start tracking: {err}")
                return
        if not self.core.started:
            self.get_logger().warn("no initial_box yet: set the initial_box parameter",
                                   throttle_duration_sec=5.0)
            return
        est = self.core.step(image)
        out = TrackedObject()
        out.header = msg.header
        out.score = est.score
        out.tracking = est.tracking
        out.memory = est.memory
        out.stm_size = est.stm_size
        out.ltm_size = est.ltm_size
        out.gram_determinant = est.gram_determinant
        out.gamma = est.gamma
        if est.tracking:
            out.box = [float(v) for v in est.box]
        if est.position is not None:
            out.position.x, out.position.y, out.position.z = (float(v) for v in est.position)
            out.position_valid = True
        self.pub_object.publish(out)
        if est.position is not None:
            point = PointStamped()
            point.header.stamp = msg.header.stamp
            point.header.frame_id = topics.WORLD_FRAME
            point.point = out.position
            self.pub_position.publish(point)
        self.frames += 1
        self._report(time.perf_counter() - t0)

    def _report(self, busy: float) -> None:
        self._window_frames += 1
        self._window_busy += busy
        elapsed = time.monotonic() - self._window_start
        if elapsed >= 10.0:
            self.get_logger().info(
                f"{self._window_frames / elapsed:.1f} frames/s, "
                f"{1000 * self._window_busy / self._window_frames:.1f} ms per frame, "
                f"{self.rejected} images rejected")
            self._window_start, self._window_frames, self._window_busy = time.monotonic(), 0, 0.0
