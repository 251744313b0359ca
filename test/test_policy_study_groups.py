"""The Fig. 6.4-like aggregation of the action-space study: which spaces make each group, and the plot."""
from __future__ import annotations

import numpy as np
import pytest

from controller_node.action_spaces import ACTION_SPACES
from policy_node.study import grouped_curves_png, space_groups


@pytest.mark.unit
def test_every_space_falls_in_exactly_one_group_of_each_aspect():
    aspects = space_groups(list(ACTION_SPACES))
    joint_cartesian = aspects["joint vs Cartesian"]
    assert sorted(joint_cartesian["joint"]) == sorted(["JP", "JV", "JT", "OI_JP", "MI_JP", "OI_JV", "MI_JV"])
    assert sorted(joint_cartesian["Cartesian"]) == sorted(["CP", "CV", "OI_CP", "MI_CP", "OI_CV", "MI_CV"])
    order = aspects["order (joint spaces)"]
    assert order == {"position": ["JP", "OI_JP", "MI_JP"], "velocity": ["JV", "OI_JV", "MI_JV"], "torque": ["JT"]}
    integration = aspects["integration (without JT)"]
    assert sorted(integration["base"]) == ["CP", "CV", "JP", "JV"]
    assert sorted(integration["OI"]) == ["OI_CP", "OI_CV", "OI_JP", "OI_JV"]
    assert sorted(integration["MI"]) == ["MI_CP", "MI_CV", "MI_JP", "MI_JV"]
    for aspect, groups in aspects.items():
        members = [s for group in groups.values() for s in group]
        assert len(members) == len(set(members)), aspect


@pytest.mark.unit
def test_the_grouped_plot_is_written_from_the_runs_curves(tmp_path):
    rng = np.random.default_rng(0)
    steps = np.sort(rng.uniform(0, 1000, 50))
    curves = {space: [(steps, rng.normal(100, 5, steps.size)) for _ in range(2)] for space in ("JP", "JV", "CV", "OI_CV")}
    path = tmp_path / "grouped.png"
    grouped_curves_png(curves, 1000, path, "test")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 10_000
