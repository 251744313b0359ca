"""bags.completeness: a lost /joint_states message shows as a gap over 1 ms; resent stamps do not count."""
from __future__ import annotations

import numpy as np
import pytest

from bags.completeness import joint_state_completeness, main, stamp_gaps
from bags.durable_writer import DurableWriter
from bags.typestore import typestore
from panda_common import topics

pytestmark = pytest.mark.unit


def _bag(path, stamps_ms) -> None:
    T = typestore().types
    with DurableWriter(path, "sqlite3") as w:
        c = w.add_connection(topics.JOINT_STATES.name, topics.JOINT_STATES.type)
        for i, ms in enumerate(stamps_ms):
            header = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=0, nanosec=ms * 1_000_000),
                                              frame_id="")
            w.serialize_and_write(c, (i + 1) * 1_000_000, T["sensor_msgs/msg/JointState"](
                header=header, name=[], position=np.zeros(7), velocity=np.zeros(7), effort=np.zeros(0)))


def test_stamp_gaps_counts_unique_stamps():
    stamps, gap = stamp_gaps([0.0, 0.001, 0.001, 0.002, 0.005])
    assert len(stamps) == 4 and gap == pytest.approx(0.003)
    assert stamp_gaps([0.5])[1] is None


def test_a_lost_message_is_found_and_a_resend_is_not(tmp_path, capsys):
    _bag(tmp_path / "runs" / "whole" / "bag", [0, 1, 1, 1, 2, 3, 4])  # the lockstep bridge resends step 1
    _bag(tmp_path / "runs" / "lossy" / "bag", [0, 1, 2, 5, 6])
    assert joint_state_completeness(tmp_path / "runs" / "whole" / "bag") | {"bag": ""} == {
        "bag": "", "joint_state_stamps": 5, "span_ms": 5, "largest_gap_ms": 1}
    out = tmp_path / "rows.csv"
    assert main([str(tmp_path / "runs"), "--csv", str(out)]) == 1
    printed = capsys.readouterr().out
    assert "lossy/bag: 5 stamps over 7 ms, largest gap 3 ms" in printed and "2 bags, 1 with" in printed
    assert out.read_text().splitlines()[1:] == ["lossy/bag,5,7,3", "whole/bag,5,5,1"]
    assert main([str(tmp_path / "runs" / "whole" / "bag")]) == 0
