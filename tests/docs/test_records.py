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


def _copy_docs(tmp_path: Path, *names: str) -> Path:
    root = tmp_path / "repo"
    shutil.copytree(ROOT / "records", root / "records")
    (root / "docs").mkdir()
    for name in names:
        shutil.copy(ROOT / name, root / name)
    assert rec.check(root) == []
    return root


def test_a_figure_edited_by_hand_in_a_generated_sentence_is_reported(tmp_path: Path) -> None:
    root = _copy_docs(tmp_path, "docs/tasks.md", "docs/datasets.md", "docs/policy.md")
    for name, old, new in (
        ("docs/tasks.md", "about 100 N", "about 90 N"),
        ("docs/datasets.md", "about 112 frames/s", "about 120 frames/s"),
        ("docs/policy.md", "| 1 | 172-178 | 186 |", "| 1 | 172-178 | 180 |"),
    ):
        path = root / name
        text = path.read_text()
        assert old in text, (name, old)
        path.write_text(text.replace(old, new, 1))
        assert [p.split(":")[0] for p in rec.check(root)] == [name]
        path.write_text(text)
    assert rec.check(root) == []


def test_a_figure_written_by_hand_outside_a_block_is_reported(tmp_path: Path) -> None:
    root = _copy_docs(tmp_path, "docs/policy.md", "docs/tasks.md")
    path = root / "docs/policy.md"
    text = path.read_text()
    path.write_text(text.replace("## Presets\n", "## Presets\n\nOne chunk takes 12.5 ms, 1.8x faster: 49/50.\n", 1))
    problems = rec.check(root)
    assert [p.split("'")[1] for p in problems] == ["12.5 ms", "1.8x", "49/50"], problems
    assert all(p.startswith("docs/policy.md:") for p in problems)
    # Specifications are not measurements: sizes and limits are code spans; a spring's rate, an image's pixels.
    assert rec.stray_figures("a `10 s` limit, `4.5 cm` cubes, spring 300 N/m, 96x96 images, the 1e-4 tolerance") == []
    assert rec.stray_figures("```\nstage 3: 35 ms\n```\n") == []


def test_a_line_names_its_records_and_a_known_figure(tmp_path: Path) -> None:
    records = rec.load_records(ROOT / "records")
    line = rec.Line(("task-stack",), "stack: {task-stack:pooled} ({task-stack:seeds}; {task-stack:measured})")
    assert line.render(records, lambda t: t) == (
        "stack: 28/100 = 28 % (20.1–37.5 %) (10/50, 18/50; 2026-12-18, [`8da9e07`](records/task-stack.json))\n"
    )
    with pytest.raises(rec.RecordError, match="does not list"):
        rec.Line(("task-stack",), "{demo-press-button:result}").render(records, lambda t: t)
    with pytest.raises(rec.RecordError, match="unknown figure"):
        rec.Line(("task-stack",), "{task-stack:nope}").render(records, lambda t: t)
    with pytest.raises(rec.RecordError, match="no cell"):
        rec.Line(("task-stack",), "{task-stack:cell.nope}").render(records, lambda t: t)


def test_what_a_measurement_did_not_keep_is_not_recorded_never_guessed(tmp_path: Path) -> None:
    base = json.loads((ROOT / "records" / "lerobot-recording-rate.json").read_text())
    assert base["commit"] == base["date"] == base["command"] == rec.NOT_RECORDED
    rec.validate(base)
    with pytest.raises(rec.RecordError, match="not a git hash"):
        rec.validate({**base, "commit": "unknown"})
    with pytest.raises(rec.RecordError, match="not YYYY-MM-DD"):
        rec.validate({**base, "date": "December"})
    records = rec.load_records(ROOT / "records")
    shown = {i for table in rec.TABLES.values() for i in table.ids}
    for rid, record in records.items():
        if record.get("superseded_by"):
            assert rid not in shown, f"{rid} is superseded by {record['superseded_by']} but still shown"
            assert record["superseded_by"] in records, rid


def test_a_percentage_written_by_hand_is_reported_but_not_an_interval_level(tmp_path: Path) -> None:
    root = _copy_docs(tmp_path, "docs/policy.md", "docs/demo.md")
    path = root / "docs/policy.md"
    text = path.read_text()
    begin = text.index("<!-- records:begin policy-fresh-expert -->")
    end = text.index(rec.END, begin) + len(rec.END)
    hand = "- `--fresh-expert` took press_button from 60 % to 100 %; `xr1 demo` uses it."
    path.write_text(text[:begin] + hand + text[end:])
    problems = rec.check(root)
    assert [p.split("'")[1] for p in problems] == ["60 %", "100 %"], problems
    assert rec.stray_figures("48/50 = 96% of the seeds") == [(1, "48/50"), (1, "96%")]
    assert rec.stray_figures("the 95 % CI, a 95 % interval, (Wilson 95 % confidence)") == []


def test_every_doc_is_clean_and_rates_and_gains_are_told_apart() -> None:
    docs = {p.as_posix() for p in rec.doc_files(ROOT)}
    assert {
        "README.md",
        "docs/architecture.md",
        "docs/troubleshooting.md",
        "checkpoints/xr1-sim-base/README.md",
    } <= docs
    for name in sorted(docs):
        assert rec.stray_figures((ROOT / name).read_text()) == [], name
    assert rec.stray_figures("65–650 episodes/min per pairing") == [(1, "650 episodes/min")]
    assert rec.stray_figures("the MIT servo (kp 30–80 N·m/rad)") == []


def test_lengths_angles_and_durations_are_figures_in_prose_and_settings_in_code_spans() -> None:
    prose = "the cap sank 12 mm, 2-3 cm beside it, 0.3 rad off, 30 µs a cycle (30 us), touched at 1.3-1.6 s"
    assert [f for _, f in rec.stray_figures(prose)] == ["12 mm", "2-3 cm", "0.3 rad", "30 µs", "30 us", "1.3-1.6 s"]
    spans = "the cap sank `12 mm`, `2-3 cm` beside it, `0.3 rad` off, `30 µs` a cycle (`30 us`), touched at `1.3-1.6 s`"
    assert rec.stray_figures(spans) == []
    # Not figures: speeds, a torque gain, a 2 x 2 design, words after a number, an interval's level.
    assert rec.stray_figures("5 cm/s, 0.3 rad/s, kp 80 N·m/rad, the 2 x 2 below, 3 seeds, 2 steps, the 95 % CI") == []


def test_a_new_document_is_checked_for_figures_as_it_comes(tmp_path: Path) -> None:
    root = _copy_docs(tmp_path, "docs/tasks.md")
    (root / "docs" / "new.md").write_text("# New\n\nThe expert touches the button at 1.3 s, `1 cm` a key press.\n")
    assert [p.split("'")[1] for p in rec.check(root)] == ["1.3 s"]
    assert all(p.startswith("docs/new.md:3:") for p in rec.check(root))
