"""The bridge's camera in a process of its own: state snapshots in, rgb8 pixels out (ROS-free).

MuJoCo renders without the GIL, but the Python around each frame (scene update, copies) holds
it for milliseconds, and a camera thread in the bridge's process then delays the 1 kHz physics
thread, which needs the GIL to step and publish. In a separate process the render competes only
for CPU, at a lower priority (niceness) the operating system enforces without any lock to invert.

A frame shows the state of its snapshot (``sim_bridge.camera.render_state``: the kinematics of
the snapshot's qpos and mocap poses), so it is the same image the thread rendered; lockstep stays
deterministic because the bridge waits for each frame there.
"""
from __future__ import annotations

import multiprocessing as mp
import os
import signal
import sys
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from multiprocessing.connection import Connection

    import mujoco

NICENESS = 10  # of the render process: the physics and the controller come first on a busy machine


@dataclass
class Frame:
    stamp_ns: int
    pixels: bytes  # height x width x 3, rgb8


def _worker(conn: Connection, width: int, height: int, niceness: int) -> None:
    import mujoco

    from sim_bridge.camera import render_state

    # The bridge owns this process's lifetime: a Ctrl-C or a launcher's SIGTERM reaches the whole
    # process group, and the bridge, which stops the camera in its teardown, must not find its
    # renderer gone mid-frame. If the bridge dies instead, recv() sees the pipe close and this ends.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    try:
        os.nice(niceness)
    except OSError as error:  # the bridge's stderr, i.e. its log
        print(f"sim_bridge camera: rendering at the bridge's priority ({error})", file=sys.stderr, flush=True)
    renderer = data = model = None
    try:
        while True:
            item = conn.recv()
            if item is None:
                break
            kind, payload = item
            if kind == "model":
                if renderer is not None:
                    renderer.close()
                model = payload
                renderer = mujoco.Renderer(model, height, width)
                data = mujoco.MjData(model)
                continue
            stamp_ns, qpos, mocap_pos, mocap_quat = payload
            pixels = render_state(renderer, model, data, qpos, mocap_pos, mocap_quat)
            conn.send(Frame(stamp_ns, pixels.tobytes()))
    except (EOFError, KeyboardInterrupt):
        pass
    finally:
        if renderer is not None:
            renderer.close()


class RenderProcess:
    """One render worker; ``render`` sends a snapshot, ``frame`` receives its image (in order)."""

    def __init__(self, width: int, height: int, niceness: int = NICENESS) -> None:
        # spawn: a fork of the bridge would copy its DDS participant and threads.
        context = mp.get_context("spawn")
        self._conn, child = context.Pipe()
        self._process = context.Process(target=_worker, args=(child, width, height, niceness),
                                        name="sim_bridge_camera", daemon=True)
        self._process.start()
        child.close()
        self._model: tuple[object, int] | None = None

    def render(self, model: mujoco.MjModel, stamp_ns: int, qpos: np.ndarray, mocap_pos: np.ndarray,
               mocap_quat: np.ndarray, model_version: int = 0) -> None:
        """``model_version``: the scene's count of changes to the model itself (``PandaSim.model_version``:
        the obstacle scene writes each episode's obstacle sizes and colours into it); the worker gets
        a fresh copy when it or the model changes."""
        if self._model is None or model is not self._model[0] or model_version != self._model[1]:
            self._conn.send(("model", model))  # MjModel pickles (a new scene after a task change)
            self._model = (model, model_version)
        self._conn.send(("state", (stamp_ns, qpos, mocap_pos, mocap_quat)))

    def frame(self, timeout: float) -> Frame | None:
        """The next rendered frame, or None if none came within ``timeout`` s."""
        try:
            if not self._conn.poll(timeout):
                return None
            return self._conn.recv()
        except (EOFError, OSError):  # the worker is gone; ``alive`` says so
            self._process.join(timeout=1.0)
            return None

    @property
    def alive(self) -> bool:
        return self._process.is_alive()

    def close(self) -> None:
        try:
            self._conn.send(None)
        except (BrokenPipeError, OSError):
            pass
        self._process.join(timeout=5.0)
        if self._process.is_alive():
            self._process.kill()
            self._process.join(timeout=2.0)
        self._conn.close()
