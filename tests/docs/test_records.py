"""Every table between records markers is what its records generate, and every record is complete.

The figures of README.md, docs/ and the model cards come from records/*.json (``xr1cli/records.py``); a table edited
by hand, or a record changed without re-rendering, fails here with the file named.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from xr1cli import records as rec

ROOT = Path(__file__).resolve().parents[2]


def test_every_generated_table_matches_its_records() -> None:
    problems = rec.check(ROOT)
    assert not problems, "\n".join(problems)


def test_every_record_is_complete_and_named_by_its_id() -> None:
    records = rec.load_records(ROOT / "records")
    assert len(records) >= 40
    for rid, record in records.items():
        assert record["machine"], rid
        if record["result"]["metric"] == "success" and record["counts"]:
            pooled = 100 * sum(record["successes"]) / sum(record["counts"])
            assert abs(pooled - record["result"]["value"]) < 0.5, f"{rid}: result does not match its counts"


def test_every_table_names_existing_records_and_is_shown_somewhere() -> None:
    records = rec.load_records(ROOT / "records")
    shown = {m["name"] for p in rec.doc_files(ROOT) for m in rec.BEGIN.finditer((ROOT / p).read_text())}
    for name, table in rec.TABLES.items():
        assert set(table.ids) <= set(records), name
        assert name in shown, f"table {name} is in no document"


def test_a_hand_edited_table_or_a_changed_record_is_reported(tmp_path: Path) -> None:
    root = tmp_path / "repo"
    shutil.copytree(ROOT / "records", root / "records")
    (root / "docs").mkdir()
    for name in ("README.md", "docs/results.md"):
        shutil.copy(ROOT / name, root / name)
    assert rec.check(root) == []

    readme = root / "README.md"
    text = readme.read_text()
    begin = text.index("<!-- records:begin readme -->")
    row = text.index("\n| ", text.index("|---", begin)) + 3  # the first cell of the first row
    readme.write_text(text[:row] + "hand-edited " + text[row:])
    assert [p.split(":")[0] for p in rec.check(root)] == ["README.md"]
    rec.render(root)
    assert rec.check(root) == []

    path = root / "records" / "task-stack.json"
    record = json.loads(path.read_text())
    record["successes"] = [11, 18]
    path.write_text(json.dumps(record))
    assert sorted(p.split(":")[0] for p in rec.check(root)) == ["README.md", "docs/results.md"]


def test_an_unknown_table_or_a_missing_end_marker_is_an_error(tmp_path: Path) -> None:
    records = rec.load_records(ROOT / "records")
    with pytest.raises(rec.RecordError, match="unknown table 'nope'"):
        rec.render_text("<!-- records:begin nope -->\n<!-- records:end -->\n", Path("x.md"), records)
    with pytest.raises(rec.RecordError, match="has no"):
        rec.render_text("<!-- records:begin tasks -->\n| a |\n", Path("x.md"), records)


def test_write_record_fills_commit_date_machine_and_refuses_bad_records(tmp_path: Path) -> None:
    path = rec.write_record(
        "bench-smoke",
        title="a smoke run",
        command="python benchmarks/x.py --smoke",
        training_seeds=[0],
        eval_seeds="100000-100009",
        counts=[10],
        successes=[7],
        result=rec.success_result([7], [10]),
        out_dir=tmp_path,
    )
    record = rec.validate(json.loads(path.read_text()))
    assert record["result"]["value"] == 70.0 and record["result"]["low"] < 70 < record["result"]["high"]
    assert len(record["commit"]) >= 7 and record["date"].count("-") == 2 and "core" in record["machine"]
    assert rec.load_records(tmp_path)["bench-smoke"]["successes"] == [7]
    with pytest.raises(rec.RecordError, match="do not fit"):
        rec.write_record(
            "bad",
            title="t",
            command="c",
            counts=[10],
            successes=[11],
            training_seeds=[0],
            result=rec.success_result([1], [10]),
            out_dir=tmp_path,
        )
    assert not (tmp_path / "bad.json").exists()


def test_wilson_matches_the_documented_intervals() -> None:
    assert rec.success_result([48, 50, 49], [50, 50, 50]) == {
        "metric": "success",
        "value": 98.0,
        "unit": "%",
        "low": 94.3,
        "high": 99.3,
        "interval": "Wilson",
    }
    assert rec.success_result([10, 18], [50, 50])["low"] == 20.1


def test_the_cli_check_exits_nonzero_on_a_stale_table(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    root = tmp_path / "repo"
    shutil.copytree(ROOT / "records", root / "records")
    (root / "README.md").write_text("<!-- records:begin readme -->\nstale\n<!-- records:end -->\n")
    assert rec.main(["check", "--root", str(root)]) == 1
    assert "README.md" in capsys.readouterr().err
    assert rec.main(["render", "--root", str(root)]) == 0
    assert rec.main(["check", "--root", str(root)]) == 0
