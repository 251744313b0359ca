"""The one rosbags typestore: ROS 2 Jazzy's standard types plus msg_defs.

Bags are written and read without a ROS runtime, so the .msg files of
msg_defs are registered with rosbags from their text. The files are found in
the source tree, or in an installed ``share/msg_defs/msg`` on the ament path.
"""
from __future__ import annotations

import functools
import os
from pathlib import Path

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

SOURCE_MSG_DIR = Path(__file__).resolve().parent.parent / "msg_defs" / "msg"


def msg_defs_dir() -> Path:
    """Where msg_defs' .msg files are: the source tree first, then the ament prefixes."""
    if SOURCE_MSG_DIR.is_dir():
        return SOURCE_MSG_DIR
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        candidate = Path(prefix) / "share" / "msg_defs" / "msg"
        if prefix and candidate.is_dir():
            return candidate
    raise FileNotFoundError("msg_defs/msg not found in the source tree nor on AMENT_PREFIX_PATH")


@functools.lru_cache(maxsize=1)
def typestore() -> Typestore:
    """Jazzy typestore with every msg_defs message registered (cached; treat as read-only)."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types: dict = {}
    for path in sorted(msg_defs_dir().glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(), f"msg_defs/msg/{path.stem}"))
    if not types:
        raise FileNotFoundError(f"no .msg files in {msg_defs_dir()}")
    store.register(types)
    return store
