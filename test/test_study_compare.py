"""study_compare: bag_study tables side by side, each success rate with its Wilson interval."""
import json

import pytest

from panda_bringup.study import SpaceResult, write_reports
from panda_bringup.study_compare import compare, main
from panda_common.statistics import wilson_interval as wilson

pytestmark = pytest.mark.unit


def _study(tmp_path, name, sr_gap, episodes=10):
    out = tmp_path / name
    out.mkdir()
    rows = [SpaceResult("reach", "JV", 400_000, 100.0, 1.5, episodes=episodes, sr_gap=sr_gap, acc_gap_cm=1.0,
                        ecv_pct=1.0, nte=0.01, ote_rad=0.001, ote_cm=0.1),
            SpaceResult("reach", "JT", 40_000, 4.0, 19.0, errors=["seed 0: a node died"])]
    write_reports(rows, "reach", name, episodes, out)
    return out


def test_each_study_is_a_column_with_wilson_intervals(tmp_path):
    a, b = _study(tmp_path, "gap", 100.0), _study(tmp_path, "gap_harsh", 60.0)
    text, rows = compare("reach", [("gap", a), ("gap_harsh", b)])
    lo, hi = wilson(6, 10)
    assert f"| JV | 100 | 100 [{wilson(10, 10)[0]:.0f}, 100] (10) | 1.0 | 60 [{lo:.0f}, {hi:.0f}] (10) | 1.0 |" in text
    assert "| JT | 4 | – | – | – | – |" in text  # a space whose runs failed
    assert rows[0]["studies"]["gap_harsh"]["successes"] == 6
    assert 31.0 < lo < 31.6 and 83.0 < hi < 83.5  # Wilson's interval for 6 of 10, by hand: 31.3 to 83.2


def test_the_command_writes_both_files_and_refuses_a_missing_study(tmp_path):
    a = _study(tmp_path, "gap", 100.0)
    assert main(["gap=" + str(a), "--out", str(tmp_path / "cmp")]) == 0
    assert json.loads((tmp_path / "cmp.json").read_text())[0]["action_space"] == "JV"
    assert (tmp_path / "cmp.md").read_text().startswith("### reach")
    with pytest.raises(SystemExit):
        main(["gap=" + str(tmp_path / "nowhere"), "--out", str(tmp_path / "cmp2")])
    with pytest.raises(SystemExit):
        main(["just_a_dir", "--out", str(tmp_path / "cmp3")])
