"""The camera-geometry record of chapter 7 (policy_node.obstacle.camera_geometry): unit axes, and image
motion per metre that a pinhole camera at that distance gives."""
from __future__ import annotations

import json

import numpy as np
import pytest

from policy_node.obstacle import camera_geometry

pytestmark = pytest.mark.unit


def test_the_path_axes_split_into_image_and_depth_as_a_pinhole_camera_sees_them(tmp_path):
    assert camera_geometry.main(["--layout", "offset_large", "--episodes", "40", "--out", str(tmp_path / "g")]) == 0
    result = json.loads((tmp_path / "g.json").read_text())
    axes = result["axes"]
    for a in axes.values():
        shares = np.array([a["image_right"], a["image_down"], a["optical_axis"]])
        assert np.linalg.norm(shares) == pytest.approx(1.0, abs=1e-9)
    # A sideways metre at distance d moves the image by f / d pixels, all of it along u (the side axis is
    # horizontal and across the optical axis in this scene).
    from sim_bridge.camera import intrinsics
    from sim_bridge.simulation import PandaSim
    sim = PandaSim("obstacle", seed=0, n_obstacles=1)
    try:
        f = intrinsics(sim.model, 128, 128)[0, 0]
    finally:
        sim.close()
    side, d = axes["side"], result["camera_distance_m"]["mean"]
    assert abs(side["px_per_m_u"]) == pytest.approx(f / d * abs(side["image_right"]), rel=0.1)
    assert abs(side["px_per_m_v"]) < 0.05 * abs(side["px_per_m_u"])
    assert "| up |" in (tmp_path / "g.md").read_text()
    with pytest.raises(SystemExit):
        camera_geometry.main(["--episodes", "1"])
