"""The bridge's render process draws what the simulator itself renders, also after resets that write
new obstacle sizes and colours into the model (the process holds a copy of it)."""
import numpy as np
import pytest

from sim_bridge.render_process import RenderProcess
from sim_bridge.simulation import PandaSim

pytestmark = pytest.mark.unit


def test_frames_after_obstacle_resets_equal_the_simulators_own():
    sim = PandaSim("obstacle", 0, n_obstacles=1)
    renderer = RenderProcess(96, 96)
    try:
        for seed in (1, 2, 3):
            sim.reset(seed=seed)
            renderer.render(sim.model, seed, sim.data.qpos.copy(), sim.data.mocap_pos.copy(),
                            sim.data.mocap_quat.copy(), sim.model_version)
            frame = renderer.frame(60.0)
            assert frame is not None and frame.stamp_ns == seed
            pixels = np.frombuffer(frame.pixels, np.uint8).reshape(96, 96, 3)
            assert np.array_equal(pixels, sim.render(96, 96)), f"episode {seed}: the process drew a stale scene"
    finally:
        renderer.close()
        sim.close()
