"""Message field conversions the nodes share: stamps and sensor_msgs/Image pixels.

ROS-free at import (numpy only): the functions read and write the fields of the
message objects (``sec``/``nanosec`` of a builtin_interfaces/Time; ``width``,
``height``, ``encoding``, ``step``, ``data`` of an Image), so rclpy messages,
rosbags messages and tests all use them alike.
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    import array

    from sensor_msgs.msg import Image

NS_PER_S = 1_000_000_000

# encoding -> (channels, bytes per channel) of the encodings :func:`decode_rgb` turns into RGB.
ENCODINGS = {"rgb8": (3, 1), "bgr8": (3, 1), "rgba8": (4, 1), "bgra8": (4, 1),
             "mono8": (1, 1), "mono16": (1, 2)}
RGB8_BGR8 = ("rgb8", "bgr8")


def stamp_ns(stamp: Any) -> int:
    """A builtin_interfaces/Time (``sec``, ``nanosec``) as integer nanoseconds."""
    return stamp.sec * NS_PER_S + stamp.nanosec


def stamp_s(stamp: Any) -> float:
    """A builtin_interfaces/Time in seconds, as ``sec + nanosec * 1e-9`` (not via ns: the same float)."""
    return stamp.sec + stamp.nanosec * 1e-9


def set_stamp(stamp: Any, ns: int) -> None:
    """Write integer nanoseconds ``ns`` into a builtin_interfaces/Time in place."""
    stamp.sec, stamp.nanosec = divmod(int(ns), NS_PER_S)


def decode_rgb(width: int, height: int, encoding: str, step: int,
               data: bytes | bytearray | memoryview | array.array | np.ndarray, is_bigendian: bool = False,
               encodings: tuple[str, ...] | dict = RGB8_BGR8) -> np.ndarray:
    """Image fields -> (height, width, 3) uint8 RGB; ValueError saying why it cannot be.

    ``encodings``: those accepted (of :data:`ENCODINGS`; an alpha channel is dropped, mono
    repeated, mono16 keeps its high byte). Row padding (``step`` beyond a row's bytes) is
    skipped; ``data`` must be exactly ``step * height`` bytes, as sensor_msgs/Image defines.
    The result may share memory with ``data`` (read-only for a message's bytes): copy to keep it.
    """
    if encoding not in encodings or encoding not in ENCODINGS:
        raise ValueError(f"unsupported encoding {encoding!r}; expected one of {sorted(encodings)}")
    if width <= 0 or height <= 0:
        raise ValueError(f"empty image ({width}x{height})")
    channels, depth = ENCODINGS[encoding]
    row_bytes = width * channels * depth
    if step < row_bytes:
        raise ValueError(f"step {step} < {row_bytes} bytes per row of a {width}-px {encoding} image")
    buffer = data.view(np.uint8).ravel() if isinstance(data, np.ndarray) else np.frombuffer(data, dtype=np.uint8)
    if buffer.size != step * height:
        raise ValueError(f"data has {buffer.size} bytes, expected step*height = {step * height}")
    rows = buffer.reshape(height, step)[:, :row_bytes]
    if depth == 2:
        pixels = rows.copy().view(">u2" if is_bigendian else "<u2").reshape(height, width)
        image = (pixels >> 8).astype(np.uint8)[..., None]
    else:
        image = rows.reshape(height, width, channels)
    if encoding in ("bgr8", "bgra8"):
        return image[..., 2::-1]
    if channels == 4:
        return image[..., :3]
    if channels == 1:
        return np.repeat(image, 3, axis=2)
    return image


def image_to_rgb(msg: Image, encodings: tuple[str, ...] | dict = RGB8_BGR8) -> np.ndarray:
    """A sensor_msgs/Image as a C-contiguous (H, W, 3) uint8 RGB array; ValueError otherwise."""
    return np.ascontiguousarray(decode_rgb(msg.width, msg.height, msg.encoding, msg.step, msg.data,
                                           bool(msg.is_bigendian), encodings))

