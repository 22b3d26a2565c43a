"""Result records: one JSON file per measured result, and the tables generated from them.

Every figure the README and docs quote lives in one record under ``records/`` (``records/<id>.json``), with what
produced it: the command, the commit, the date, the machine, the training and evaluation seeds, the counts and the
result with its interval. The tables in ``README.md``, ``docs/*.md`` and the model cards are generated from these
records between marker comments::

    <!-- records:begin NAME -->
    (generated: do not edit; `python -m xr1cli.records render`)
    <!-- records:end -->

``python -m xr1cli.records render`` rewrites every such block; ``python -m xr1cli.records check`` exits 1 and names
each block that differs from what its records generate (``tests/docs/test_records.py`` runs it). ``NAME`` is a key
of :data:`TABLES`: a :class:`Table`, or a :class:`Line`, a sentence or bullet whose figures are filled in from
records. In the documents of :data:`FIGURE_DOCS` a measured figure (``12.3 ms``, ``48/50``, ``1.5x``, ``985
frames/s``, ...) outside every block is also reported by ``check``: a figure written by hand has no record.

A record's fields (``id`` … ``notes`` are required; ``null`` where a field does not apply)::

    id              "demo-press-button" (the file name without .json)
    title           what was measured, one line
    command         the command that measured it, as run
    commit          short hash of the code measured (``git rev-parse --short HEAD``)
    date            YYYY-MM-DD
    machine         e.g. "2-core no-GPU VM"
    training_seeds  [0, 1, 2] or null
    eval_seeds      "100000-100049" or null
    counts          episodes per training seed, [50, 50, 50], or null
    successes       successes per training seed, [48, 50, 49], or null
    result          {"metric", "value", "unit", "low", "high", "interval"}: interval names the kind of the
                    95 % interval ("Wilson", "paired bootstrap") or "range" for a measured spread
    notes           what a reader must know to use the figure (load, caveats), or ""
    label, doc, cells  optional: a short row label, the doc that discusses it, extra table cells by column name
    documented      optional: the commit that first wrote the figure into a doc, where the code measured is
                    not recorded
    supersedes      optional: the earlier figures (record ids or text) this one replaces
    superseded_by   optional: the record that replaces this one (such a record is shown in no table)

``command``, ``commit``, ``date`` and ``machine`` may be ``"not recorded"`` where the measurement did not keep them:
a record states what is known, never a guess.

Writing a record from a benchmark::

    from xr1cli.records import write_record

    write_record(
        "demo-press-button",
        title="make demo: press_button on ur5e from xr1-sim-base",
        command="xr1 demo --seed N (N = 0, 1, 2)",
        training_seeds=[0, 1, 2], eval_seeds="100000-100049",
        counts=[50, 50, 50], successes=[48, 50, 49],
        result=success_result([48, 50, 49], [50, 50, 50]),
        notes="stage 3 in 133-137 s on both cores",
    )

``commit``, ``date`` and ``machine`` are filled in from the working tree and the host unless given; the record
goes to ``records/`` (or ``out_dir``). Then ``python -m xr1cli.records render`` updates the tables that show it.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import math
import os
import platform
import re
import subprocess
import sys
import textwrap
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RECORDS_DIR = ROOT / "records"
REQUIRED = (
    "id",
    "title",
    "command",
    "commit",
    "date",
    "machine",
    "training_seeds",
    "eval_seeds",
    "counts",
    "successes",
    "result",
    "notes",
)
RESULT_KEYS = ("metric", "value", "unit", "low", "high", "interval")
NOT_RECORDED = "not recorded"
BEGIN = re.compile(r"<!-- records:begin (?P<name>[A-Za-z0-9_.-]+) -->\n")
END = "<!-- records:end -->"
# The files whose tables are generated; render/check read only these.
DOC_GLOBS = ("README.md", "docs/*.md", "checkpoints/*/README.md")


class RecordError(ValueError):
    """A record that is missing a field, has a wrong type, or a table that names an unknown record."""


# --- reading and writing ------------------------------------------------------------------------------------------


def validate(record: dict, source: str = "record") -> dict:
    """Check a record's fields and types; return it unchanged.

    Raises:
        RecordError: naming the file and the field.
    """
    missing = [k for k in REQUIRED if k not in record]
    if missing:
        raise RecordError(f"{source}: missing field(s) {', '.join(missing)}")
    if not re.fullmatch(r"[a-z0-9][a-z0-9-]*", record["id"]):
        raise RecordError(f"{source}: id {record['id']!r} must be lower-case words joined by '-'")
    if record["commit"] != NOT_RECORDED and not re.fullmatch(r"[0-9a-f]{7,40}", record["commit"]):
        raise RecordError(f"{source}: commit {record['commit']!r} is not a git hash (or {NOT_RECORDED!r})")
    if record["date"] != NOT_RECORDED:
        try:
            dt.date.fromisoformat(record["date"])
        except (TypeError, ValueError):
            raise RecordError(f"{source}: date {record['date']!r} is not YYYY-MM-DD (or {NOT_RECORDED!r})") from None
    for key in ("documented",):
        if key in record and not re.fullmatch(r"[0-9a-f]{7,40}", str(record[key])):
            raise RecordError(f"{source}: {key} {record[key]!r} is not a git hash")
    result = record["result"]
    if not isinstance(result, dict) or [k for k in RESULT_KEYS if k not in result]:
        raise RecordError(f"{source}: result needs the keys {', '.join(RESULT_KEYS)}")
    counts, successes = record["counts"], record["successes"]
    if (counts is None) != (successes is None):
        raise RecordError(f"{source}: counts and successes go together")
    if counts is not None:
        if len(counts) != len(successes) or any(s > c or s < 0 for s, c in zip(successes, counts, strict=True)):
            raise RecordError(f"{source}: successes {successes} do not fit counts {counts}")
        seeds = record["training_seeds"]
        if seeds is not None and len(seeds) != len(counts):
            raise RecordError(f"{source}: {len(counts)} counts for {len(seeds)} training seeds")
    return record


def load_records(records_dir: Path = RECORDS_DIR) -> dict[str, dict]:
    """Every record under ``records_dir``, by id, validated (a file's name must be its id)."""
    records: dict[str, dict] = {}
    for path in sorted(records_dir.glob("*.json")):
        record = validate(json.loads(path.read_text()), source=str(path))
        if record["id"] != path.stem:
            raise RecordError(f"{path}: id {record['id']!r} differs from the file name")
        records[record["id"]] = record
    return records


def wilson(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """The 95 % Wilson score interval of a success rate, as fractions."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def success_result(successes: Sequence[int], counts: Sequence[int], digits: int = 1) -> dict:
    """A ``result`` for pooled successes: the rate and its Wilson interval in %, rounded to ``digits``."""
    s, n = sum(successes), sum(counts)
    low, high = wilson(s, n)
    return {
        "metric": "success",
        "value": round(100 * s / n, digits),
        "unit": "%",
        "low": round(100 * low, digits),
        "high": round(100 * high, digits),
        "interval": "Wilson",
    }


def _git_commit(root: Path) -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True, text=True)
    except OSError:
        return "0000000"
    return out.stdout.strip() or "0000000"


def describe_machine() -> str:
    """E.g. "2-core no-GPU VM": the cores, and the GPU when torch sees one."""
    cores = os.cpu_count() or 1
    gpu = "no-GPU"
    try:
        import torch

        if torch.cuda.is_available():
            gpu = torch.cuda.get_device_name(0)
    except ImportError:
        pass
    kind = "VM" if platform.system() == "Linux" else platform.system()
    return f"{cores}-core {gpu} {kind}"


def write_record(
    id: str,
    *,
    title: str,
    command: str,
    result: dict,
    training_seeds: list[int] | None = None,
    eval_seeds: str | None = None,
    counts: list[int] | None = None,
    successes: list[int] | None = None,
    notes: str = "",
    commit: str | None = None,
    date: str | None = None,
    machine: str | None = None,
    out_dir: Path | None = None,
    **extra: object,
) -> Path:
    """Write (or replace) ``records/<id>.json`` for a benchmark's result; return its path.

    ``commit``, ``date`` and ``machine`` default to the working tree's HEAD, today and :func:`describe_machine`.
    ``extra`` holds the optional fields (``label``, ``doc``, ``cells``).

    Raises:
        RecordError: if the record is not valid (nothing is written then).
    """
    record = {
        "id": id,
        "title": title,
        "command": command,
        "commit": commit or _git_commit(ROOT),
        "date": date or dt.date.today().isoformat(),
        "machine": machine or describe_machine(),
        "training_seeds": training_seeds,
        "eval_seeds": eval_seeds,
        "counts": counts,
        "successes": successes,
        "result": result,
        "notes": notes,
        **extra,
    }
    validate(record, source=id)
    out = Path(out_dir) if out_dir is not None else RECORDS_DIR
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{id}.json"
    tmp = path.with_suffix(".json.part")
    tmp.write_text(json.dumps(record, indent=2, ensure_ascii=False) + "\n")
    os.replace(tmp, path)
    return path


# --- formatting ---------------------------------------------------------------------------------------------------


def num(value: float | int, signed: bool = False) -> str:
    """A number as its record holds it (an int without a point, a float as written), thousands with commas."""
    text = f"{value:,}"
    return f"+{text}" if signed and value > 0 else text.replace("-", "−")


def format_result(result: dict) -> str:
    """``98 % (94.3–99.3 %)``, ``+79 [+62, +93] points``, ``2.8–4.1 ms``, ``35.9 ms``."""
    unit = result["unit"] or ""
    sep = "" if unit in ("", "x", "×") else " "
    value, low, high = result["value"], result["low"], result["high"]
    if result["metric"] == "difference":
        text = num(value, signed=True)
        if low is not None:
            text += f" [{num(low, signed=True)}, {num(high, signed=True)}]"
        return f"{text} {unit}".rstrip()
    if value is None:
        return f"{num(low)}–{num(high)}{sep}{unit}"
    text = f"{num(value)}{sep}{unit}"
    if low is not None:
        text += f" ({num(low)}–{num(high)}{sep}{unit})" if unit == "%" else f" ({num(low)}–{num(high)})"
    return text


def per_seed(record: dict) -> str:
    """``48/50, 50/50, 49/50`` (one per training seed), or ``–``."""
    if record["counts"] is None:
        return "–"
    return ", ".join(f"{s}/{c}" for s, c in zip(record["successes"], record["counts"], strict=True))


def pooled(record: dict) -> str:
    """``147/150 = 98 % (94.3–99.3 %)`` for success records, else the formatted result."""
    if record["counts"] is None or record["result"]["metric"] != "success":
        return format_result(record["result"])
    return f"{sum(record['successes'])}/{sum(record['counts'])} = {format_result(record['result'])}"


@dataclass(frozen=True)
class Column:
    """One column of a generated table: its header and the cell of a record (``link`` gives a relative path)."""

    header: str
    cell: Callable[[dict, Callable[[str], str]], str]


def field(name: str, header: str | None = None) -> Column:
    """A column showing a record field (or ``cells[name]``, or ``label`` falling back to ``title``)."""

    def cell(record: dict, link: Callable[[str], str]) -> str:
        if name == "label":
            return record.get("label") or record["title"]
        if name in record.get("cells", {}):
            return record["cells"][name]
        value = record.get(name)
        return "–" if value in (None, "") else str(value)

    return Column(header or name, cell)


def measured(record: dict, link: Callable[[str], str]) -> str:
    """``2026-12-18, 1d2f271`` with the commit linked to the record file (``record`` where it is not recorded)."""
    target = link("records/" + record["id"] + ".json")
    commit = f"`{record['commit']}`" if record["commit"] != NOT_RECORDED else "commit not recorded"
    return f"{record['date']}, [{commit}]({target})"


def measured_column(header: str = "measured") -> Column:
    """``2026-12-18, 1d2f271`` with the commit linked to the record file."""
    return Column(header, measured)


def doc_column(header: str = "details") -> Column:
    return Column(header, lambda r, link: f"[{r['doc']}]({link(r['doc'])})" if r.get("doc") else "–")


SEEDS = Column("per training seed", lambda r, link: per_seed(r))
POOLED = Column("result (95 % interval)", lambda r, link: pooled(r))
RESULT = Column("result", lambda r, link: format_result(r["result"]))


@dataclass(frozen=True)
class Table:
    """A generated table: the records it shows, in order, and its columns."""

    ids: tuple[str, ...]
    columns: tuple[Column, ...]


class _Figure:
    """A record as a ``str.format`` field: ``{id:SPEC}`` with SPEC one of :data:`_SPECS` or ``cell.NAME``."""

    def __init__(self, record: dict, link: Callable[[str], str]) -> None:
        self.record, self.link = record, link

    def __format__(self, spec: str) -> str:
        r = self.record
        if spec.startswith("cell."):
            name = spec[len("cell.") :]
            if name not in r.get("cells", {}):
                raise RecordError(f"record {r['id']!r} has no cell {name!r}")
            return r["cells"][name]
        if spec not in _SPECS:
            raise RecordError(f"unknown figure {spec!r} of record {r['id']!r}; use {', '.join(_SPECS)} or cell.NAME")
        return _SPECS[spec](r, self.link)


_SPECS: dict[str, Callable[[dict, Callable[[str], str]], str]] = {
    "": lambda r, link: format_result(r["result"]),
    "result": lambda r, link: format_result(r["result"]),
    "pooled": lambda r, link: pooled(r),
    "seeds": lambda r, link: per_seed(r),
    "value": lambda r, link: num(r["result"]["value"]),
    "measured": measured,
    "record": lambda r, link: f"[record]({link('records/' + r['id'] + '.json')})",
    "date": lambda r, link: r["date"],
    "commit": lambda r, link: r["commit"],
    "command": lambda r, link: r["command"],
}


@dataclass(frozen=True)
class Line:
    """A generated sentence, paragraph or bullet: ``text`` with ``{record-id:SPEC}`` fields filled from records.

    ``text`` is wrapped at :data:`WIDTH` characters; a bullet (``- ``) continues indented by two spaces.
    """

    ids: tuple[str, ...]
    text: str

    def render(self, records: dict[str, dict], link: Callable[[str], str]) -> str:
        fields = {rid: _Figure(records[rid], link) for rid in self.ids}
        try:
            text = self.text.format_map(fields)
        except KeyError as exc:
            raise RecordError(f"line names record {exc.args[0]!r} that it does not list in ids") from None
        indent = "  " if text.startswith("- ") else ""
        paragraphs = [
            textwrap.fill(
                " ".join(par.split()),
                width=WIDTH,
                subsequent_indent=indent,
                break_long_words=False,
                break_on_hyphens=False,
            )
            for par in text.split("\n\n")
        ]
        return "\n\n".join(paragraphs) + "\n"


WIDTH = 115


def _standard(*ids: str, extra: tuple[Column, ...] = ()) -> Table:
    return Table(ids, (field("label", "what"), SEEDS, POOLED, *extra, measured_column()))


TASK_IDS = (
    "demo-press-button-reporting",
    "demo-press-button",
    "task-open-drawer",
    "task-pick-place",
    "task-stack",
    "task-handover",
)
SCRATCH_IDS = (
    "scratch-press-button",
    "scratch-baseline-press-button",
    "scratch-gap-press-button",
    "scratch-open-drawer",
    "scratch-pick-place",
    "scratch-handover",
    "scratch-stack",
)
HELDOUT_IDS = (
    "heldout-xr1-base-50",
    "heldout-nouvmc-base-50",
    "heldout-scratch-50",
    "heldout-gap-nouvmc-50",
    "heldout-gap-scratch-50",
    "heldout-xr1-base-20",
    "heldout-nouvmc-base-20",
    "heldout-scratch-20",
    "heldout-gap-scratch-20",
    "heldout-gap-nouvmc-20",
)
FRESH_IDS = (
    "fresh-every-weight",
    "fresh-image-encoder",
    "fresh-backbone",
    "fresh-expert",
    "fresh-state-input",
    "fresh-all",
)
BENCH_IDS = (
    "bench-xr1",
    "bench-baseline",
    "bench-baseline-stage1-expert",
    "bench-motion-only",
    "bench-vision-only",
    "bench-no-align",
    "bench-dt",
)
CURVE_IDS = ("curve-xr1-400", "curve-xr1-1000", "curve-nouvmc-1000", "curve-gap-1000", "curve-gap-train-stem")
SYSTEM_IDS = (
    "policy-chunk-onnx-idle",
    "policy-chunk-onnx",
    "policy-onnx-parity-demo",
    "policy-chunk-latency",
    "train-throughput",
    "sim-step",
    "experts-solved",
    "data-throughput",
    "lerobot-h264",
    "can-cycle",
    "slcan-read",
    "piper-cycle",
    "piper-press-button",
    "stage1-phase-retrieval",
)

TABLES: dict[str, Table | Line] = {
    "readme": Table(
        (
            "demo-press-button-reporting",
            "curve-gap-1000",
            "task-open-drawer",
            "heldout-gap-nouvmc-50",
            "task-pick-place",
            "task-stack",
            "task-handover",
            "bench-xr1",
            "bench-baseline-stage1-expert",
            "policy-chunk-onnx-idle",
        ),
        (field("label", "what"), POOLED, measured_column(), doc_column()),
    ),
    "tasks": _standard(*TASK_IDS, extra=(field("budget", "demos, stage-3 steps"), field("wall", "stage-3 wall"))),
    "curve": _standard(*CURVE_IDS, extra=(field("wall", "stage-3 wall"),)),
    "heldout": _standard(*HELDOUT_IDS),
    "fresh": _standard(*FRESH_IDS),
    "scratch": _standard(*SCRATCH_IDS, extra=(field("budget", "cost"),)),
    "bench": _standard(
        *BENCH_IDS, extra=(field("vs_baseline", "minus baseline"), field("vs_control", "minus control"))
    ),
    "chunking": Table(
        ("chunking-press-button-reporting", "chunking-press-button", "chunking-open-drawer", "chunking-pick-place"),
        (
            field("label", "task (checkpoints)"),
            field("replan", "`replan:10`"),
            Column("`guided:10`", lambda r, link: per_seed(r)),
            Column("difference, 95 % interval", lambda r, link: format_result(r["result"])),
            measured_column(),
        ),
    ),
    "system": Table(SYSTEM_IDS, (field("label", "what"), RESULT, field("command"), measured_column())),
    "base-model-card": _standard("demo-press-button", "task-open-drawer", "heldout-gap-nouvmc-50", "task-pick-place"),
    "nouvmc-model-card": _standard("curve-nouvmc-1000", "heldout-nouvmc-base-50", "heldout-nouvmc-base-20"),
    "codes-model-card": _standard("stage1-perplexity", "stage1-vision-code-use", "stage1-phase-retrieval"),
    # docs/tasks.md
    "press-button-force": Line(
        ("press-button-contact-force",),
        "- `press_button`: a 8 × 8 × 3 cm base with a 4 cm cap on a slide joint `button_slide` (spring 300 N/m, a"
        " stiff limit at 12 mm as the hard stop). Cap and base do not collide with each other (an explicit contact"
        " exclusion: the base is welded to the world, so MuJoCo's parent-child filter does not cover it); with that"
        " contact on, pressing pushes the cap into its base, about {press-button-contact-force:result} at the"
        " fingers ({press-button-contact-force:measured}).",
    ),
    # docs/datasets.md
    "lerobot-throughput": Table(
        ("lerobot-h264", "lerobot-av1"),
        (
            field("codec"),
            field("export_wall", "export [frames/s]"),
            field("export_cpu", "export [frames per CPU-second]"),
            field("import_wall", "import [frames/s]"),
            field("import_cpu", "import [frames per CPU-second]"),
            field("video"),
            measured_column(),
        ),
    ),
    "lerobot-recording": Line(
        ("lerobot-h264", "lerobot-recording-rate"),
        "The wall rates move with the machine's load, which the records' notes give; the CPU-second columns are the"
        " steadier figure. SVT-AV1 spreads its work over its own threads, which is why its wall rate beats its"
        " CPU-second rate. LeRobot's own recording (`LeRobotDataset.add_frame` / `save_episode`, AV1) runs at about"
        " {lerobot-recording-rate:result} on this machine (quoted, not measured by an xr1 benchmark:"
        " {lerobot-recording-rate:record}), so an import or export costs a small fraction of a recording. Per frame,"
        " an export decodes two JPEGs and encodes two video frames (the encoder dominates; AV1 costs about three"
        " times H.264 per CPU-second); an import decodes two video frames, encodes two JPEGs and writes the MCAP.",
    ),
}


def render_table(name: str, records: dict[str, dict], doc_path: Path, root: Path = ROOT) -> str:
    """The markdown of table ``name`` for a file at ``doc_path`` (links relative to it).

    Raises:
        RecordError: for an unknown table or a record the table names that does not exist.
    """
    if name not in TABLES:
        raise RecordError(f"unknown table {name!r}; tables: {', '.join(sorted(TABLES))}")
    table = TABLES[name]
    missing = [i for i in table.ids if i not in records]
    if missing:
        raise RecordError(f"table {name!r} names missing record(s): {', '.join(missing)}")

    def link(target: str) -> str:
        return os.path.relpath(root / target, (root / doc_path).parent).replace(os.sep, "/")

    if isinstance(table, Line):
        return table.render(records, link)

    lines = [
        "| " + " | ".join(c.header for c in table.columns) + " |",
        "|" + "---|" * len(table.columns),
    ]
    for rid in table.ids:
        cells = [c.cell(records[rid], link).replace("|", "\\|").replace("\n", " ") for c in table.columns]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def render_text(text: str, doc_path: Path, records: dict[str, dict], root: Path = ROOT) -> str:
    """``text`` with every marker block replaced by its generated table.

    Raises:
        RecordError: for a block without its end marker, or an unknown table.
    """
    out, pos = [], 0
    for match in BEGIN.finditer(text):
        if match.start() < pos:
            raise RecordError(f"{doc_path}: nested records:begin {match['name']}")
        end = text.find(END, match.end())
        if end < 0:
            raise RecordError(f"{doc_path}: records:begin {match['name']} has no {END}")
        out.append(text[pos : match.end()])
        out.append(render_table(match["name"], records, doc_path, root))
        pos = end
    out.append(text[pos:])
    return "".join(out)


def doc_files(root: Path = ROOT) -> list[Path]:
    """The files whose tables are generated, relative to ``root``."""
    return sorted({p.relative_to(root) for g in DOC_GLOBS for p in root.glob(g)})


# The documents whose every measured figure comes from a record: one outside a records block is reported.
FIGURE_DOCS = ("docs/tasks.md", "docs/datasets.md", "docs/policy.md")
# What a measured figure looks like: a time, a rate, a size, a count of successes, a ratio, a force.
FIGURE = re.compile(
    r"(?<![\w.-])\d(?:[\d,.]*\d)?(?:-\d[\d,.]*)?\s?(?:ms|min|frames/s|samples/s|GFLOP/s|GFLOP|MFLOP|MiB|GiB|N(?!/))(?![\w/])"
    r"|\b\d+/\d{2,}\b"
    r"|\b\d+(?:\.\d+)?x(?![\w×])"
)


def stray_figures(text: str) -> list[tuple[int, str]]:
    """(line number, figure) for each measured figure outside records blocks and code fences."""
    found, in_block, in_fence = [], False, False
    for n, line in enumerate(text.splitlines(), 1):
        if line.startswith("```"):
            in_fence = not in_fence
            continue
        if BEGIN.match(line + "\n"):
            in_block = True
            continue
        if line.startswith(END):
            in_block = False
            continue
        if in_block or in_fence:
            continue
        prose = re.sub(r"`[^`]*`|\]\([^)]*\)|<!--.*?-->", "", line)  # code spans, link targets, comments
        found += [(n, m.group(0)) for m in FIGURE.finditer(prose)]
    return found


def check(root: Path = ROOT, records_dir: Path | None = None) -> list[str]:
    """One line per file whose generated tables differ from its records, and per figure written by hand in a
    document of :data:`FIGURE_DOCS` (empty when all agree)."""
    records = load_records(records_dir or root / "records")
    problems = []
    for rel in doc_files(root):
        text = (root / rel).read_text()
        if render_text(text, rel, records, root) != text:
            names = [m["name"] for m in BEGIN.finditer(text)]
            problems.append(f"{rel}: tables {', '.join(names)} differ from records/ (python -m xr1cli.records render)")
        if rel.as_posix() in FIGURE_DOCS:
            problems += [
                f"{rel}:{n}: the figure {fig!r} is written by hand: give it a record and a records block"
                for n, fig in stray_figures(text)
            ]
    return problems


def render(root: Path = ROOT, records_dir: Path | None = None) -> list[Path]:
    """Rewrite every generated table; return the files that changed."""
    records = load_records(records_dir or root / "records")
    changed = []
    for rel in doc_files(root):
        text = (root / rel).read_text()
        new = render_text(text, rel, records, root)
        if new != text:
            (root / rel).write_text(new)
            changed.append(rel)
    return changed


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m xr1cli.records", description=__doc__.splitlines()[0])
    parser.add_argument("action", choices=["render", "check", "list"])
    parser.add_argument("--root", type=Path, default=ROOT, help="the repository root (default: this checkout)")
    args = parser.parse_args(argv)
    try:
        if args.action == "render":
            for rel in render(args.root):
                print(f"rewrote {rel}")
            return 0
        if args.action == "list":
            for rid, record in load_records(args.root / "records").items():
                print(f"{rid:32s} {record['date']} {record['commit']}  {pooled(record)}")
            return 0
        problems = check(args.root)
    except RecordError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    for line in problems:
        print(line, file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
