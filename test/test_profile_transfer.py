"""policy_node.profile_transfer: each (space, condition) evaluated once into its own file, the table made from
every file, bad conditions refused."""
import json

import pytest

from policy_node.profile_transfer import main, parse_condition

pytestmark = pytest.mark.unit


def test_conditions_name_a_profile_and_a_delay():
    assert parse_condition("gap") == ("gap", 0)
    assert parse_condition("gap_harsh+d2") == ("gap_harsh", 2)
    for bad, message in (("moon", "unknown profile"), ("gap+dx", "integer"), ("gap+d-1", ">= 0")):
        with pytest.raises(ValueError, match=message):
            parse_condition(bad)


def test_each_cell_is_evaluated_once_and_the_table_has_every_file(tmp_path, capsys):
    assert main(["--spaces", "JV", "--conditions", "nominal", "gap_harsh+d1", "--out", str(tmp_path),
                 "--no-progress"]) == 0
    cells = {p.name: p.stat().st_mtime_ns for p in tmp_path.glob("JV_*.json")}
    assert set(cells) == {"JV_nominal.json", "JV_gap_harsh+d1.json"}
    delayed = json.loads((tmp_path / "JV_gap_harsh+d1.json").read_text())
    assert delayed["profile"] == "gap_harsh" and delayed["action_delay"] == 1 and delayed["episodes"] == 27
    assert main(["--spaces", "JV", "--conditions", "nominal", "--out", str(tmp_path), "--no-progress"]) == 0
    assert {p.name: p.stat().st_mtime_ns for p in tmp_path.glob("JV_*.json")} == cells  # nothing rerun
    table = (tmp_path / "table.md").read_text()
    assert "| space | nominal | gap_harsh+d1 |" in table and table.count("| JV |") == 1
    rows = json.loads((tmp_path / "table.json").read_text())
    assert len(rows) == 2 and all(lo <= r["success_rate"] <= hi for r in rows for lo, hi in [r["success_ci95"]])


def test_the_success_interval_is_wilsons():
    from policy_node.profile_transfer import success_interval

    lo, hi = success_interval({"episodes": 27, "success_rate": 100.0 * 23 / 27})
    assert abs(lo - 67.52) < 0.01 and abs(hi - 94.08) < 0.01  # scipy's Wilson interval for 23 of 27
    lo, hi = success_interval({"episodes": 27, "success_rate": 0.0})
    assert lo == 0.0 and 12.0 < hi < 13.0


def test_a_bad_condition_or_an_unshipped_space_is_refused(tmp_path):
    with pytest.raises(SystemExit):
        main(["--conditions", "moon", "--out", str(tmp_path)])
    with pytest.raises(SystemExit):
        main(["--task", "push", "--spaces", "JP", "--out", str(tmp_path)])
    assert not list(tmp_path.glob("*.json"))
