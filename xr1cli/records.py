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
records. In every one of these documents (:data:`DOC_GLOBS`) a measured figure (``12.3 ms``, ``48/50``, ``1.5x``,
``60 %``, ``985 frames/s``, ``12 mm``, ``0.3 rad``, ``1.3-1.6 s``, ...) outside every block is also reported by
``check`` (:data:`FIGURE`): a figure written by hand has no record. A setting, a limit the code enforces or a size
defined in code is a code span (`` `4.5 cm` ``, ideally naming its constant), not a figure.

A record's fields (``id`` … ``notes`` are required; ``null`` where a field does not apply)::

    id              "demo-press-button" (the file name without .json)
    title           what was measured, one line
    command         the command that measured it, as run
    commit          short hash of the code measured (``git rev-parse --short HEAD``)
    date            YYYY-MM-DD
    machine         e.g. "2-core no-GPU VM (AMD EPYC, AVX-512, L2 1024K)"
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
import contextlib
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
# The files whose tables are generated and whose figures must come from records; render/check read only these,
# and a document added under them is checked as it comes.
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
    """E.g. "2-core no-GPU VM (AMD EPYC, AVX-512, L2 1024K)": the cores, the GPU when torch sees one, and the CPU.

    The CPU's vector unit and cache are named because a VM of one size runs on more than one host generation
    (AVX2 with 512 KiB of L2 per core, or AVX-512 with 1 MiB), and a timing is a figure of the host it ran on."""
    cores = os.cpu_count() or 1
    gpu = "no-GPU"
    try:
        import torch

        if torch.cuda.is_available():
            gpu = torch.cuda.get_device_name(0)
    except ImportError:
        pass
    kind = "VM" if platform.system() == "Linux" else platform.system()
    return f"{cores}-core {gpu} {kind} ({describe_cpu()})"


def describe_cpu() -> str:
    """The CPU's model, its widest vector unit and its L2 per core, from Linux's /proc and /sys (else the platform's
    processor name)."""
    info: dict[str, str] = {}
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            info.setdefault(key.strip(), value.strip())
    if not info:
        return platform.processor() or "CPU unknown"
    flags = info.get("flags", "").split()
    vector = "AVX-512" if "avx512f" in flags else "AVX2" if "avx2" in flags else "no AVX2"
    l2 = ""
    with contextlib.suppress(OSError):
        l2 = ", L2 " + Path("/sys/devices/system/cpu/cpu0/cache/index2/size").read_text().strip()
    return f"{info.get('model name', 'CPU unknown')}, {vector}{l2}"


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
            return r["cells"][name].replace("**", "")  # a table's bold is not a sentence's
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
        paragraphs = [_fill(par) for par in text.split("\n\n")]
        return "\n\n".join(paragraphs) + "\n"


def _fill(par: str) -> str:
    """``par`` wrapped at :data:`WIDTH`, never inside a code span (a span split over two lines is no setting)."""
    protected = re.sub(r"`[^`\n]*`", lambda m: m.group(0).replace(" ", "\0"), " ".join(par.split()))
    return textwrap.fill(
        protected,
        width=WIDTH,
        subsequent_indent="  " if par.startswith("- ") else "",
        break_long_words=False,
        break_on_hyphens=False,
    ).replace("\0", " ")


WIDTH = 115


def _standard(*ids: str, extra: tuple[Column, ...] = ()) -> Table:
    return Table(ids, (field("label", "what"), SEEDS, POOLED, *extra, measured_column()))


PICK_PLACE_RECIPE = (
    "corrections-pick-place-demos"  # the 150-demonstration recipe: the corrections benchmark's demos arm
)


def _against_recipe(ids: tuple[str, ...], head: str, recipe: str, difference: tuple[str, str]) -> Table:
    """pick_place arms beside the runs of its 150-demonstration recipe (one record, named ``recipe`` here), each
    arm's paired difference to it from its cell ``difference[1]`` under the heading ``difference[0]``."""
    title, cell = difference
    return Table(
        (PICK_PLACE_RECIPE, *ids),
        (
            Column(head, lambda r, link: recipe if r["id"] == PICK_PLACE_RECIPE else r["label"]),
            SEEDS,
            POOLED,
            Column(title, lambda r, link: r["cells"].get(cell, "-")),
            measured_column(),
        ),
    )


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
STAGE1_CHOOSING_IDS = tuple(
    f"stage1-choosing-{r}"
    for r in (
        "b",
        "b1200",
        "k1",
        "k2",
        "k3",
        "k4",
        "k5",
        "k6",
        "k7",
        "k8",
        "k10",
        "k12",
        "k13",
        "k14",
        "k15",
        "k15l",
        "k15s1",
        "bs1",
        "k16",
        "c1",
    )
) + ("stage1-base-recipe-defaults", "stage1-base-recipe-1500")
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
    "policy-avx512-onnx-2",
    "deploy-demo-onnx-avx512",
    "policy-chunk-onnx-idle",
    "policy-chunk-onnx",
    "policy-onnx-parity-demo",
    "policy-idle-eager-1",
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

# a latency row of benchmarks/policy.py measured in two runs
ENGINE_RUN_COLUMNS = (
    field("engine"),
    field("threads"),
    field("median", "median (run 1 / run 2)"),
    field("p99"),
    field("floor", "× floor"),
    field("floor_shapes", "× floor at shapes"),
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
            "policy-avx512-onnx-2",
        ),
        (field("label", "what"), POOLED, measured_column(), doc_column()),
    ),
    "tasks": _standard(*TASK_IDS, extra=(field("budget", "demos, stage-3 steps"), field("wall", "stage-3 wall"))),
    "curve": _standard(*CURVE_IDS, extra=(field("wall", "stage-3 wall"),)),
    "heldout": _standard(*HELDOUT_IDS),
    "corrections": _standard(
        "corrections-pick-place-round0",
        "corrections-pick-place-demos",
        "corrections-pick-place-corrections",
        extra=(field("vs_demos", "corrections - demos (paired)"),),
    ),
    "robustness-pick-place": _standard(
        *(f"robustness-pick-place-{c}" for c in ("clean", "lighting", "table", "background", "distractors", "objects")),
        extra=(field("vs_clean", "vs clean (paired)"),),
    ),
    "robustness-press-button": _standard(
        *(
            f"robustness-press-button-{c}"
            for c in ("clean", "lighting", "table", "background", "distractors", "objects")
        ),
        extra=(field("vs_clean", "vs clean (paired)"),),
    ),
    "robustness-press-button-notes": Line(
        tuple(f"robustness-press-button-{c}" for c in ("lighting", "table", "background", "distractors", "objects")),
        "Trained on clean scenes, the button policy keeps its success when the light changes"
        " ({robustness-press-button-lighting:cell.vs_clean}) and loses a quarter to a half of its episodes when the"
        " table's look ({robustness-press-button-table:cell.vs_clean}), the background"
        " ({robustness-press-button-background:cell.vs_clean}), added objects"
        " ({robustness-press-button-distractors:cell.vs_clean}) or the objects' look"
        " ({robustness-press-button-objects:cell.vs_clean}) change: the same order as pick_place's. Three training"
        " seeds, so this is the recipe's property rather than one checkpoint's; training on perturbed scenes (the"
        " recorder does not perturb yet) is what would move it.",
    ),
    "pick-place-demos": _against_recipe(
        ("pick-place-300-demos", "pick-place-150-demos-reporting", "pick-place-300-demos-reporting"),
        "pick_place, 3,000 steps",
        "150 demonstrations (the recipe), choosing block",
        ("300 - 150 (paired)", "vs_150"),
    ),
    "image-shift": _against_recipe(
        ("image-shift-pick-place-4",),
        "pick_place, 150 demonstrations",
        "no shift",
        ("shift - no shift (paired)", "vs_none"),
    ),
    "pick-place-deploy-levers": _against_recipe(
        ("pick-place-deploy-noise0", "pick-place-deploy-guided5", "pick-place-deploy-ensemble"),
        "pick_place, 150 demonstrations, deployed with",
        "the defaults (`guided:10`, noise 1)",
        ("minus the defaults (paired)", "vs_default"),
    ),
    "corrections-notes": Line(
        ("corrections-pick-place-demos", "corrections-pick-place-corrections"),
        "At this size one round of corrections did not help: {corrections-pick-place-corrections:pooled} against"
        " {corrections-pick-place-demos:pooled} with as many more demonstrations, a difference of"
        " {corrections-pick-place-corrections:cell.vs_demos} whose interval spans both signs at two training seeds."
        " Every trial reached the takeover unsolved and the expert completed each of them (the records' notes), so"
        " the corrections are as many episodes as the demonstrations, but shorter: they start at the takeover"
        " (`--takeover-after 1.5:6`) and hold none of the reach from reset, which the two folders' equal weights"
        " then halve (a likely reason, not measured). Not measured yet: more rounds, a later takeover window, the"
        " folders weighted by frames.",
    ),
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
    # docs/bench.md
    "backbone-probe": Table(
        ("probe-xr1-sim-base", "probe-xr1-sim-base-nouvmc", "probe-untrained"),
        (
            field("label", "checkpoint"),
            field("stem_between", "stem: variance between scenes"),
            field("between", "backbone image tokens: variance between scenes"),
            field("r2", "R² button x, y (tokens mean-pooled, all frames)"),
            field("r2_flat", "R² x, y (tokens flat, all frames)"),
            field("r2_reset", "R² x, y (tokens flat, reset frames only)"),
            measured_column(),
        ),
    ),
    # docs/results.md
    "stage1-defaults": Table(
        tuple(f"stage1-choosing-{r}" for r in ("b", "bs1", "k15", "k15s1", "b1200", "k15l"))
        + ("stage1-base-recipe-defaults", "stage1-base-recipe-1500"),
        (
            field("label", "run"),
            field("options", "learn-codes options"),
            field("steps"),
            field("seed"),
            field(
                "fresh_front",
                "front camera, fresh press_button windows: constant positions, entries (median), sequences",
            ),
            field("fresh_motion", "motion, fresh"),
            field("retrieval", "MC->VC own window / chance"),
            measured_column(),
        ),
    ),
    # docs/recording.md
    "corrections-why": Line(
        ("task-pick-place",),
        "A fine-tuned policy fails where it drifts to states no demonstration visited: on pick_place its first grasp"
        " lands {task-pick-place:cell.first_grasp} beside the cube ({task-pick-place:measured}), and nothing in the"
        " demonstrations shows what to do from there. `--policy` records what the scripted expert does from exactly"
        " those states: each trial resets to its seed, the policy drives the robot, and at the takeover the expert"
        " takes over from the state the policy left; only the expert's steps are written. Fine-tuning on the"
        " demonstrations and these corrections together teaches the policy the way back.",
    ),
    "expert-phases": Table(
        (
            "expert-phases-press-button",
            "expert-phases-pick-place",
            "base-first-grasp-pick-place",
            "expert-phases-stack",
            "expert-phases-open-drawer",
            "expert-phases-handover",
        ),
        (field("label", "task"), field("phases", "when, from reset"), measured_column()),
    ),
    "expert-takeover": Table(
        tuple(
            f"expert-takeover-{r}"
            for r in (
                "ur5e-pick-place",
                "ur5e-stack",
                "ur5e-open-drawer",
                "ur5e-press-button",
                "ur5e-dual-pick-place",
                "ur5e-dual-stack",
                "ur5e-dual-open-drawer",
                "ur5e-dual-press-button",
                "ur5e-dual-handover",
                "agilex-dual-handover",
            )
        ),  # fmt: skip
        (
            field("label", "robot"),
            field("task"),
            field("drift", "expert success after `drift`"),
            field("random", "after `random`"),
            measured_column(),
        ),
    ),
    # docs/stage1.md
    "stage1-bench": Table(
        ("stage1-bench-cpu", "stage1-step-adhoc", "stage1-bench-learn-8", "stage1-bench-tiny-5"),
        (field("what", "command"), field("summary", "result"), measured_column()),
    ),
    "stage1-collapse": Line(
        ("stage1-collapse-400",),
        "**Collapse, measured {stage1-collapse-400:date}.** The base model's stage 1 (`cpu` preset, 400 steps on the"
        ' 12-pairing mix of docs/base-model.md) was "{stage1-collapse-400:cell.summary}", yet from step 200 on every'
        " logged batch used exactly {stage1-collapse-400:cell.entries} entries on both branches, perplexity"
        " {stage1-collapse-400:value} ({stage1-collapse-400:record}): one entry per code position for all 16 samples"
        " of a batch, so the codes did not depend on the input. Stage 2 then regressed them almost perfectly from the"
        " first hundreds of steps ({stage1-collapse-400:cell.stage2}): targets a constant could fit. The demo's"
        ' 60-step stage 1 of the same day was near the same point (perplexity 14.9 / 13.6). An "active" codebook'
        " is therefore not a learned one. Since then the stage-1 summary and the demo's summary say `COLLAPSED (...)`"
        " when a logged batch used no more entries than one sample has code positions (`quantizer.collapse_note`).",
    ),
    "stage1-choosing-setup": Line(
        ("stage1-choosing-f",),
        "**What moves the vision codes, measured {stage1-choosing-f:date}** (choosing runs; the 4 ur5e tasks"
        " press_button, pick_place, stack, open_drawer, 40 scripted episodes each, seeds 0-39; `cpu` preset, 300 steps"
        " of batch 16, training seed 0; the code check on its 512 training windows, and the front camera's codes on"
        " the 30 fresh press_button episodes above; the 2-core VM with three to four other jobs beside each run,"
        " {stage1-choosing-f:cell.wall} a run). One training seed each: these chose what to try next, they are not a"
        " comparison with intervals.",
    ),
    "stage1-choosing": Table(
        tuple(f"stage1-choosing-{r}" for r in ("b", "b1200", "f", "c", "h", "j")),
        (
            Column("run", lambda r, link: r.get("cells", {}).get("run") or r["label"]),
            field("alignment"),
            field("train_front", "front camera: constant positions, entries (median), sequences"),
            field("train_wrist", "wrist camera"),
            field("train_motion", "motion"),
            field("fresh_constant", "fresh front: constant, sequences"),
            field("grad", "grad into the vision encoder at step 200: align / recon"),
            measured_column(),
        ),
    ),
    "stage1-levers": Table(
        STAGE1_CHOOSING_IDS,
        (
            field("label", "run"),
            field("options", "learn-codes options"),
            field("steps"),
            field("seed"),
            field("train_front", "front camera, training windows: constant positions, entries (median), sequences"),
            field("train_wrist", "wrist camera"),
            field("train_motion", "motion"),
            field("fresh_front", "front camera, fresh press_button windows"),
            field("fresh_motion", "motion, fresh"),
            field("retrieval", "MC->VC own window / chance"),
            field("phase", "MC->VC same task and phase (chance)"),
            measured_column(),
        ),
    ),
    "stage1-levers-findings": Line(
        ("stage1-base-recipe-1500", "stage1-choosing-c1"),
        "What they say: (1) **the commitment pull was what held the vision codes still**: with the VQ beta at 0.05"
        " instead of 0.25 the front camera's codes have one constant position where the default has four (K3 against"
        " B), and the motion codes twice the entries per position; the reconstruction's gradient into the vision"
        " encoder was 0.015-0.07 against the commitment's 0.4-0.8 at beta 0.25. (2) Hiding three quarters of o_t"
        " from the decoder (K1) halves the constant positions; hiding all of it (K4) does no better, and a ten times"
        " higher learning rate collapses the vision codes completely even so (K2). (3) The usage term helps only in"
        " its final form: as a batch entropy (K5, K6) it rewarded undecided codes, and pooled over both cameras (K7,"
        " K8) the wrist camera's varied codes satisfied it while the front camera's stayed constant (K7: 8 of 13"
        " positions constant on the fresh windows). Per camera slot, as a mutual information (K12, K15), **no"
        " position is constant** on the fresh windows: 2-6 entries per position, median 4, with the beta at 0.05 on"
        " both branches (K15). (4) The `distance` posterior still pulls the vision codes to the most common motion"
        " entry (K14: 7 of 13 constant), with the usage term too (K16: 10 of 13). With training seed 1 the same"
        " recipe again has no constant position (3-8 entries per position, K15s1) where the former defaults have 5"
        " of 13 (Bs1). **Since 2026-12-25 K15's options are the `cpu` preset's defaults** (`--context-drop 0.75"
        " --vq-beta 0.05 --vision-usage-weight 1.0`; `tiny` and the paper-size presets keep the paper's VQ terms and"
        " decoder); `--context-drop 0 --vq-beta 0.25 --vision-usage-weight 0` restores the former ones. (5) At four"
        " times the steps (1,200) the same recipe gives the front camera's codes **23-29 entries at every position**"
        " (median 26) and 587 sequences on the fresh windows, the motion codes 13-21 (K15L), where the former"
        " defaults had 6 of 13 positions constant and 12 sequences (B1200). At the base model's recipe (the 12"
        " pairings of docs/base-model.md, 1,080 demonstrations, 600 steps: the last row) the new defaults leave 2 of"
        " 13 front-camera positions constant on the fresh windows (1-6 entries per position, median 4; motion 4-23):"
        " on that larger mix 600 steps are not enough. At 1,500 steps ({stage1-base-recipe-1500:cell.wall} of wall"
        " time on the 2-core VM) no position of either branch is constant on the fresh windows: the front camera's"
        " codes use 10-25 entries per position (median 16, 859 sequences), the motion codes 16-23; on the run's"
        " training windows 30-44 for the front camera, 32-42 for the wrist. That is the stage 1 the 2 x 2 experiment"
        " uses (docs/bench.md) and the one the next shipped codes get. (6) None of the 300-step runs makes a"
        " window's motion code retrieve its own vision code more than a few times as often as chance (the table's"
        " MC->VC own-window column: over 512 windows, so 1-4 hits: noise; the 1,500-step base run"
        " {stage1-base-recipe-1500:cell.retrieval} on the fresh windows and"
        " {stage1-base-recipe-1500:cell.retrieval_train} on its training windows), and a vision code's nearest"
        " neighbour in another episode agrees on the phase little more often than chance (0.31 against 0.26 for"
        " K15L, 0.31 for B): the channel posterior aligns the distributions over channels, not the codes'"
        " directions, which retrieval measures, and the `distance` posterior that would align directions collapses"
        " the vision codes. (7) `--align-posterior contrastive` (each motion code against the vision codes of the"
        " batch's other windows, InfoNCE with tau 0.1; C1) spreads the vision codes further than any other 300-step"
        " run, 13-29 entries per position on the fresh windows (median 24) and 1,039 sequences, but retrieval stays"
        " at {stage1-choosing-c1:cell.retrieval} chance (2 hits) and the phase agreement at 0.28 against 0.26; its"
        " loss fell only from 2.77 (chance over a batch of 16) to about 2.4, and its gradient into the vision"
        " encoder (8-24) was again two orders above the reconstruction's. It stays an option, not the default.",
    ),
    "stage1-detached-codes": Line(
        ("stage1-detached-codes",),
        "What the detached codes carry (`xr1 codes analyse` on the seed-0 detached run above, all 600 episodes,"
        " 91,520 windows, vision codes of `front`; {stage1-detached-codes:cell.wall} on the VM with other jobs"
        " beside it; {stage1-detached-codes:record}): motion codes {stage1-detached-codes:cell.motion_usage} of the"
        " entries (perplexity 41.6, 4,902 distinct 13-code sequences), vision codes"
        " {stage1-detached-codes:cell.vision_usage} (perplexity 22.9, 835 sequences). Nearest neighbour in another"
        " episode of the same task and phase: MC->MC **{stage1-detached-codes:value}**, VC->VC 0.140, MC->VC"
        " **0.029** against chance 0.045; same phase in any task: 0.511 / 0.178 / 0.073 against 0.091. Table 12:"
        " SE.ST. 0.97 and SE.DT. 0.97–0.98 for every task, **no gap**. So after 300 steps the motion codes separate"
        " the phases (about 0.6 of the earlier 1,100-step figure of 0.573, at about a quarter of its steps), the"
        " vision codes a little, and a motion code's nearest vision code is no better than chance: the alignment"
        " keeps a positive KL (≈1.1) over channel distributions but does not make the two branches' codes close in"
        " cosine, which is what Table 12 and MC->VC measure. The `distance` posterior and lower alignment weights"
        ' were tried on 2026-12-25 (above, "The code check"); a longer stage 1 not yet.',
    ),
    "stage1-run-a": Line(
        ("stage1-phase-retrieval",),
        "Run A (default options; 1100 steps of batch 16 in {stage1-phase-retrieval:cell.wall}, 2-core VM shared"
        " with other jobs; {stage1-phase-retrieval:measured}): 160 episodes (all successful), 24,348 windows; vision"
        " codes of the `front` camera. Final losses: vision_recon 0.126 (0.199 at step 20), motion_flow 0.209"
        " (1.77), align 8.9 (14.8; 5.0 before the codebook is seeded at step 300). Codes did not collapse: over the"
        " analysed windows motion codes use {stage1-phase-retrieval:cell.motion_usage} of the 128 entries"
        " (perplexity 43, 8,623 distinct 13-code sequences), vision codes {stage1-phase-retrieval:cell.vision_usage}"
        " (perplexity 23, 2,633 sequences).",
    ),
    "stage1-run-a-shows": Line(
        ("stage1-phase-retrieval",),
        "- **Motion codes carry the phase**: the nearest other-episode motion code is of the same phase for"
        " {stage1-phase-retrieval:cell.phase_any} of windows (chance {stage1-phase-retrieval:cell.phase_chance}), of"
        " the same task and phase for {stage1-phase-retrieval:result} (chance {stage1-phase-retrieval:cell.chance};"
        " {stage1-phase-retrieval:cell.own_skill} on the two tasks with their own skill). The raw action chunks do"
        " better still ({stage1-phase-retrieval:cell.raw_phase}): after 15 CPU minutes the 13 quantized codes keep"
        " most, not all, of what distinguishes the phases.\n\n"
        "- **Vision codes and the cross-modal match are weak**: VC->VC 0.20 against 0.09 chance (same phase) and"
        " MC->VC 0.12 against 0.09 — barely above chance; the alignment loss stayed near 9–11 after the codebook was"
        " seeded. The paper's claim that a motion code's nearest vision codes are of the same phase is **not**"
        " reproduced by this short run.\n\n"
        "- **Table 12 does not separate tasks here**: SE.ST. equals SE.DT. (mode 0.875 for every pair; means"
        " 0.865–0.876 vs 0.868–0.873). A random motion/vision code pair already has cosine 0.53 (s = 0.77: the codes"
        " share one data-seeded codebook), and the max over a source episode's ~150 frames lifts every target frame"
        " to s ≈ 0.87 whatever the task; with vision codes this weakly aligned, nothing is left to separate the"
        " tasks. The paper's gap (0.97 vs 0.60) is not reached.",
    ),
    "stage1-run-b": Line(
        ("stage1-phase-retrieval-reseed",),
        "Run B, the same with `--reseed-dead-codes` (`benchmarks/stage1_phases.py --reseed`; 1100 steps in"
        " {stage1-phase-retrieval-reseed:cell.wall}, with more load from other jobs than run A;"
        " {stage1-phase-retrieval-reseed:measured}; 128 entries re-seeded at step 200 during the quantizer warm-up,"
        " then 7–13 every 200 steps): motion codes use {stage1-phase-retrieval-reseed:cell.motion_usage} of the"
        " entries (perplexity 58, 10,121 sequences), vision codes {stage1-phase-retrieval-reseed:cell.vision_usage}"
        " (perplexity 21, 1,285).",
    ),
    # docs/policy.md
    "policy-stem": Line(
        ("stem-conv-press-button", "stem-resnet-press-button"),
        "On the demo's data the ResNet stem took press_button from {stem-conv-press-button:pooled} (conv stem,"
        " {stem-conv-press-button:measured}) to {stem-resnet-press-button:pooled} for the same training seed and"
        " the same cost per step ({stem-resnet-press-button:measured}; docs/demo.md).",
    ),
    "policy-train-speed": Line(
        ("train-throughput", "train-throughput-train-stem", "train-step-profile"),
        "Stage 3 of the demo (press_button) runs at {train-throughput:result} the samples/s of d2c9ca4's, pick_place's"
        " (stem trained) at {train-throughput-train-stem:result} c569dfe's ({train-throughput:measured}). **Where a"
        " stage-3 step went** before the changes below (the demo's `finetune --fresh-expert` from the base, batch"
        " 16, one thread, nothing else running, 20 steps timed after 3; {train-step-profile:measured}):"
        " {train-step-profile:result} = data {train-step-profile:cell.data} (JPEG decoding of frame t *and* of the"
        " future frame t + gap, which only stage-1 targets use) + forward {train-step-profile:cell.forward} (of it"
        " the image encoder's ResNet stem {train-step-profile:cell.stem}, each backbone layer"
        " {train-step-profile:cell.layer}) + backward {train-step-profile:cell.backward} + AdamW"
        " {train-step-profile:cell.adamw}.",
    ),
    "freeze-stem": Table(
        (
            "freeze-press-button-stem-trained",
            "freeze-press-button-encoder-frozen",
            "demo-press-button",
            "freeze-pick-place-stem-trained",
            "freeze-pick-place-encoder-frozen",
            "freeze-pick-place-stem-frozen",
        ),
        (field("label", "task, image encoder"), SEEDS, POOLED, measured_column()),
    ),
    "freeze-stem-approach": Line(
        ("freeze-pick-place-stem-frozen", "freeze-pick-place-encoder-frozen", "freeze-pick-place-stem-trained"),
        "The `make demo` row is press_button with `--freeze-stem`. pick_place's grasp needs image features trained on"
        " the cube: with a frozen stem the gripper's median closest approach to the cube is"
        " {freeze-pick-place-stem-frozen:cell.approach} (whole encoder frozen:"
        " {freeze-pick-place-encoder-frozen:cell.approach}), against {freeze-pick-place-stem-trained:cell.approach}"
        " with the stem trained. So pick_place and stack keep the stem trained, and get only the changes below (two"
        " threads, fewer tokens, no future frame).",
    ),
    "backbone-slots": Line(
        ("backbone-layer-slots",),
        "Each backbone layer: {backbone-layer-slots:cell.before} with the slot computed, {backbone-layer-slots:result}"
        " without ({backbone-layer-slots:measured}).",
    ),
    "threads": Table(
        ("threads-1", "threads-2-spin-default", "threads-2-passive", "threads-2-spin-20000", "threads-2-spin-1000"),
        (
            field("label", "threads, OpenMP wait"),
            field("idle", "idle machine [ms/step]"),
            field("busy", "beside one busy process [ms/step]"),
            measured_column(),
        ),
    ),
    "threads-notes": Line(
        ("threads-frozen-encoder-step", "threads-1", "threads-2-spin-1000", "ddp-two-processes"),
        "Two intra-op threads make a frozen-encoder step {threads-frozen-encoder-step:result} faster on an idle"
        " machine ({threads-frozen-encoder-step:cell.one} -> {threads-frozen-encoder-step:cell.two};"
        " {threads-frozen-encoder-step:measured}). So the CLI (`xr1cli/cli/__init__.py`, before torch loads its"
        " OpenMP runtime) caps the spin at 1,000 and `share_cores` gives torch every core: as fast as the default"
        " when the machine is idle, and beside a busy process {threads-2-spin-1000:cell.busy} against one thread's"
        " {threads-1:cell.busy} ms per step. On a machine shared with other heavy jobs set `OMP_NUM_THREADS=1`. The"
        " thread count is part of a run's arithmetic (1 and 2 threads give the same first loss and differ in the 7th"
        " digit after a few steps), so a run is bit-reproducible for a fixed thread count, which `share_cores`"
        " derives from the machine, not from its load. Two data-parallel processes of one thread each (`torchrun"
        " --nproc-per-node 2`) gave {ddp-two-processes:result} idle ({ddp-two-processes:measured}): less than two"
        " threads.",
    ),
    "train-side-by-side": Table(
        ("train-throughput-d2c9ca4", "train-throughput-c569dfe", "train-throughput"),
        (
            field("tree", "tree (press_button, the demo's 100 episodes)"),
            field("threads"),
            field("rate", "samples/s"),
            field("vs", "vs d2c9ca4"),
            field("fixed", "fixed cost"),
            field("steps", "1,000 steps"),
            field("vs_steps", "vs d2c9ca4"),
            measured_column(),
        ),
    ),
    "train-side-by-side-notes": Line(
        ("train-throughput-train-stem", "train-batch-32", "train-adamw-fused"),
        "With the stem trained (pick_place's budget, `--task pick_place --data` its 150 episodes, `--steps 100`, one"
        " round, nothing else running): c569dfe {train-throughput-train-stem:cell.old}, 9af9ac4"
        " {train-throughput-train-stem:cell.new} (**{train-throughput-train-stem:result}**;"
        " {train-throughput-train-stem:cell.vs_d2c9ca4} d2c9ca4's rate above; {train-throughput-train-stem:measured})."
        " The fixed cost is start-up plus, with a frozen stem, the once-per-run pass over every frame. Also tried:"
        " batch 32 ({train-batch-32:result} at one thread, no better per sample: the step is compute-bound;"
        " {train-batch-32:measured}), AdamW `fused=True` (optimizer {train-adamw-fused:cell.before} ->"
        " {train-adamw-fused:result} at one thread, {train-adamw-fused:cell.share} of the step; not adopted: it"
        " changes the arithmetic of every run; {train-adamw-fused:measured}), `foreach=True` (no gain).",
    ),
    "policy-floor": Line(
        ("policy-chunk-flops", "cpu-peak-rate"),
        "**The floor.** One chunk is {policy-chunk-flops:result} (`torch.utils.flop_counter`;"
        " {policy-chunk-flops:measured}): the prefix {policy-chunk-flops:cell.prefix} (the two cameras' ResNet stems"
        " {policy-chunk-flops:cell.stems} of it) and the 10 Euler steps {policy-chunk-flops:cell.euler}"
        " ({policy-chunk-flops:cell.step} each: 3 expert blocks, 128 wide, over 51 tokens that attend to 67 + 51"
        " keys). The CPU is a 2-core AMD EPYC VM that has run on two host generations (each record's machine names"
        " it): Zen 3 with AVX2 + FMA and 512 KiB of L2 per core, where two 8-wide FMA units at ~2.45 GHz make"
        " ~{cpu-peak-rate:result} float32 per core (computed: {cpu-peak-rate:record}), and a host with AVX-512 and 1"
        " MiB of L2 per core, where torch's 1024³ matmul reaches about the same rate on one thread. The benchmark"
        " measures the"
        " sustained rate of a 1024³ matmul in a hot loop on one and on two threads: **floor = FLOPs / that rate** —"
        " what a chunk costs if nothing but its arithmetic runs, at this CPU's best GEMM speed"
        " ({cpu-peak-rate:cell.floor1} on one idle core, {cpu-peak-rate:cell.floor2} on two at the peak rate). A"
        " second, looser floor uses the rate at the shapes the policy uses: the 261 dense kernels of one chunk"
        " (linears, convolutions, attentions; 51-67 rows) replayed back to back with torch's own kernels, their"
        " per-call cost included.",
    ),
    "policy-engines-avx512": Table(
        (
            "policy-avx512-eager-1",
            "policy-avx512-eager-2",
            "policy-avx512-onnx2g-1",
            "policy-avx512-onnx2g-2",
            "policy-avx512-onnx2g-spin-2",
            "policy-avx512-onnx-1",
            "policy-avx512-onnx-2",
            "policy-avx512-onnx-spin-2",
        ),
        (*ENGINE_RUN_COLUMNS, field("cpu", "CPU time / chunk"), measured_column()),
    ),
    "policy-engines-avx512-notes": Line(
        (
            "policy-avx512-onnx-1",
            "policy-avx512-onnx-2",
            "policy-avx512-onnx2g-2",
            "policy-avx512-onnx-spin-2",
            "policy-avx512-onnx2g-spin-2",
            "policy-avx512-ab",
        ),
        "On this host the onnx engine's chunk on two threads is **under 15 ms**: {policy-avx512-onnx-2:cell.median}"
        " median with one graph per chunk ({policy-avx512-onnx-2:cell.floor} the matmul floor of the same runs,"
        " {policy-avx512-onnx-2:cell.floor_shapes} the floor at the policy's shapes), and"
        " {policy-avx512-onnx2g-2:cell.median} with the graph call per Euler step it replaced; on one thread"
        " {policy-avx512-onnx-1:cell.median} ({policy-avx512-onnx-1:cell.floor} the floor). The host, not the engine"
        " change, brought it under 15 ms: the call per Euler step ran 16.7-20.9 ms on the AVX2 host (below). Timed"
        " interleaved chunk by chunk in one process ({policy-avx512-ab:measured}), one graph and a call per Euler"
        " step take the same time without spinning ({policy-avx512-ab:cell.one_1} vs {policy-avx512-ab:cell.two_1}"
        " on one thread, {policy-avx512-ab:cell.one_2} vs {policy-avx512-ab:cell.two_2} on two: slower than above"
        " because each chunk starts with the other engine's weights in the cache) and give identical chunks. Where"
        " one graph does differ is with its worker thread spinning (`OnnxEngine(spin=True)`), on an idle machine:"
        " {policy-avx512-onnx-spin-2:cell.median} against {policy-avx512-onnx2g-spin-2:cell.median} (that worker"
        " spun on the core the Python between the calls needed). Beside a busy process spinning costs several times"
        " that (the AVX2 table below), so it stays off. Without spinning, two threads gain little over one at these"
        " 51-67-row kernels: the sleeping worker is woken for each. Runs of one engine moved by up to 40 % a minute"
        " apart on this host: the two runs per row are its spread.",
    ),
    "policy-engines-idle": Table(
        ("policy-idle-eager-1", "policy-idle-eager-2", "policy-idle-onnx-1", "policy-chunk-onnx-idle"),
        (*ENGINE_RUN_COLUMNS, measured_column()),
    ),
    "policy-engines-idle-notes": Line(
        ("policy-chunk-onnx-idle",),
        "The matmul floor on two idle cores: {policy-chunk-onnx-idle:cell.matmul}; at the policy's own kernel shapes"
        " (its 261 dense kernels replayed) {policy-chunk-onnx-idle:cell.shapes}, which onnx reaches. On that host the"
        " 15 ms goal on two threads was not reached with a graph call per Euler step: GEMMs of 51-67 rows reach a"
        " third of the large-matmul rate on two threads. The one-graph engine was not measured there (the machine"
        " has run on the AVX-512 host since).",
    ),
    "policy-engines-busy": Table(
        (
            "policy-busy-eager-1",
            "policy-busy-eager-2",
            "policy-chunk-onnx",
            "policy-busy-onnx-2",
            "policy-busy-onnx-spin-2",
            "lerobot-act-latency",
        ),
        (
            field("engine"),
            field("threads"),
            field("median"),
            field("p99"),
            field("floor", "× floor"),
            field("floor_shapes", "× floor at shapes"),
            field("cpu", "CPU time / chunk"),
            measured_column(),
        ),
    ),
    "policy-engines-busy-notes": Line(
        (
            "policy-chunk-onnx",
            "policy-busy-eager-1",
            "policy-chunk-onnx-0558",
            "onnx-step-profile",
            "policy-chunk-flops",
        ),
        "The floor in that run: a 1024³ matmul at {policy-chunk-onnx:cell.matmul1}, {policy-chunk-onnx:cell.matmul2}"
        " (the second core was mostly taken); torch's kernels at the policy's shapes {policy-chunk-onnx:cell.shapes}."
        " A run three minutes later ({policy-chunk-onnx-0558:measured}) measured the matmul at"
        " {policy-chunk-onnx-0558:cell.matmul} on one thread, this CPU's peak, so a floor of"
        " **{policy-chunk-onnx-0558:cell.floor_ms}**: onnx {policy-chunk-onnx-0558:result} median (p99"
        " {policy-chunk-onnx-0558:cell.p99}, **{policy-chunk-onnx-0558:cell.floor}** that floor), eager"
        " {policy-chunk-onnx-0558:cell.eager1}; on two threads onnx {policy-chunk-onnx-0558:cell.onnx2}, eager"
        " {policy-chunk-onnx-0558:cell.eager2}.\n\n"
        "- **ONNX Runtime halves the chunk's cost for the same actions**: {policy-chunk-onnx:cell.cpu} vs"
        " {policy-busy-eager-1:cell.cpu} of CPU per chunk on one thread, {policy-chunk-onnx:cell.median} vs"
        " {policy-busy-eager-1:cell.median} median wall, and its p99 ({policy-chunk-onnx:cell.p99}) is under eager's"
        " median. One Euler step is {onnx-step-profile:result} of CPU ({policy-chunk-flops:cell.step}: "
        "{onnx-step-profile:cell.rate}; Gemm half of it, the head reshapes and transposes, concatenations and layer"
        " norms most of the rest), the prefix {onnx-step-profile:cell.prefix} (the ResNet convolutions a quarter;"
        " {onnx-step-profile:measured}). On one thread it runs at {policy-chunk-onnx:cell.floor} the matmul floor"
        " measured in the same run ({policy-chunk-onnx-0558:cell.floor} the peak-rate floor), and at or under the"
        " floor at the policy's shapes ({policy-chunk-onnx:cell.floor_shapes}: its GEMM kernels beat torch's at 51-67"
        " rows); what is left is the rate GEMMs of 51-67 rows reach and the per-node cost of ~150 small nodes per"
        " step.",
    ),
    "policy-deploy": Table(
        (
            "deploy-demo-eager-avx512",
            "deploy-demo-onnx-avx512",
            "deploy-demo-eager",
            "deploy-demo-onnx",
            "deploy-quick-eager",
            "deploy-quick-onnx-c0ab734",
            "deploy-quick-onnx",
        ),
        (
            field("label", "engine"),
            POOLED,
            field("wall", "50 episodes"),
            field("cycle", "median cycle"),
            field("p99", "p99 cycle"),
            measured_column(),
        ),
    ),
    "policy-deploy-notes": Line(
        ("deploy-quick-onnx", "deploy-can-emulate-engines"),
        "Every onnx run had the same success and the same number of steps as eager on every one of the 50 seeds,"
        " on the demo's checkpoint and on the quick demo's (its 20-step stage 3 fails often, so it tests the"
        " failures' trajectories too). The"
        " cycle is predict when due, filter, act, observe; its p99 is the steps that predict. With `--backend can"
        " --emulate --chunking async:10` ({deploy-can-emulate-engines:measured}) both engines ran"
        " {deploy-can-emulate-engines:pooled} without a trip once the graphs were built before the motors connect"
        " (built mid-episode, the export's seconds under Python's lock starve the bus threads until the motors"
        " report a lost link: `Policy.prepare`). `tests/policy/test_engine_deploy.py` checks three seeds (success,"
        " steps, ending, first chunks within 1e-3 rad). The default stays `eager`: it needs no extra, and it is the"
        " reference.",
    ),
    "policy-also-tried": Line(
        (
            "policy-torch-compile",
            "policy-busy-onnx-spin-2",
            "policy-busy-onnx-2",
            "policy-openvino",
            "policy-onnx-opset23",
            "deploy-flow-steps-3",
            "policy-chunk-regression",
        ),
        "- `torch.compile` (inductor, CPU, of the expert's velocity): the same chunk (7e-7), but"
        " {policy-torch-compile:result} to compile (a deploy would pay it at every start) and less gained than with"
        " ONNX Runtime in the same process ({policy-torch-compile:cell.chunk} vs {policy-torch-compile:cell.eager}"
        " eager, beside other jobs; {policy-torch-compile:measured}).\n\n"
        "- ONNX Runtime's transformer optimizer (`onnxruntime.transformers`, SkipLayerNorm and FastGelu fusions: 155"
        " -> 114 nodes per step): no measurable gain.\n\n"
        "- ONNX Runtime's worker threads spinning while they wait (its default): beside busy processes"
        " {policy-busy-onnx-spin-2:cell.median} against {policy-busy-onnx-2:cell.median} on two threads (the table"
        " above; `OnnxEngine(spin=True)` keeps it for an idle machine), so it is off.\n\n"
        "- OpenVINO 2026.5 (its CPU plugin reading the same two ONNX graphs, one thread): slower than ONNX Runtime"
        " (prefix {policy-openvino:result} vs {policy-openvino:cell.ort_prefix} of CPU, one Euler step"
        " {policy-openvino:cell.step} vs {policy-openvino:cell.ort_step}), and its velocity output differed from ONNX"
        " Runtime's by {policy-openvino:cell.diff} (not investigated further; {policy-openvino:measured}).\n\n"
        "- **Measured, not adopted:** the velocity graph exported by torch's dynamo exporter at opset 23 (ONNX's"
        " `Attention` operator; needs `onnxscript`) ran an Euler step in {policy-onnx-opset23:result} instead of"
        " {policy-onnx-opset23:cell.shipped} of CPU (the same step within 9e-6), but took 9 s to export instead of"
        " ~1 s ({policy-onnx-opset23:measured}).\n\n"
        "- The levers that change the actions: fewer Euler steps (`deploy --flow-steps 3` kept press_button at"
        " {deploy-flow-steps-3:pooled}; {deploy-flow-steps-3:measured}), `--action-head regression`"
        " ({policy-chunk-regression:result} per chunk, one expert pass; {policy-chunk-regression:measured}), or a"
        " smaller expert.",
    ),
    "policy-onnx-engine": Line(
        ("policy-onnx-export-chunk",),
        '- `Policy.from_checkpoint(path, engine="onnx")` (`xr1 deploy --engine onnx`; optional extra `[onnx]`) runs'
        " the same weights with ONNX Runtime instead of eager PyTorch: the same chunks within 1e-4 normalised units,"
        ' in about half the time on one thread ("Speed" below; `xr1cli/models/policy/engine.py`). The default stays'
        " `eager`: it needs no extra, and it is the reference the other engine is tested against. Its graph is"
        " exported on first use (~{policy-onnx-export-chunk:result}, {policy-onnx-export-chunk:measured});"
        " `policy.prepare(embodiment)` does that ahead, and deploy's policy source calls it before the robot"
        " connects.",
    ),
    "policy-onnx-graphs": Line(
        ("policy-onnx-export-chunk", "policy-avx512-onnx-2", "policy-avx512-onnx2g-2"),
        "- `onnx` (extra `[onnx]`): ONNX Runtime's CPU execution provider, all graph optimisations on (GEMM + bias"
        " fusion, opset 20's GELU and layer-norm kernels, constant folding, NCHWc convolutions), spinning of its"
        " worker threads off. **One graph per chunk**, exported from the module on first use"
        " (`Policy.prepare`: ~{policy-onnx-export-chunk:result} with its session and a first chunk,"
        " {policy-onnx-export-chunk:record}): images of the filled camera slots, state, the instruction's tokens,"
        " the noise and the guide -> the chunk. It is `XR1Policy.prefix` (the backbone and the expert's per-layer"
        " keys/values: the KV cache) followed by `XR1Policy.integrate` (the Euler loop, the guide and the padded"
        " dims: the code eager runs) traced, with the Euler steps unrolled, so only the order of float32 sums"
        " differs. A chunk without a guide runs the same graph with guide weights 0. It replaced a graph for the"
        " prefix and a graph call per Euler step (11 calls, with Python and copies between them): the same chunks"
        " bit for bit, as fast without spinning and faster with its worker thread spinning (the table below). The"
        " language encoder runs in PyTorch, once per"
        " instruction (its output depends on the text alone).",
    ),
    # docs/tasks.md
    "press-button-force": Line(
        ("press-button-contact-force",),
        "- `press_button`: a `8 × 8 × 3 cm` base (`BASE_HALF`) with a `4 cm` cap on a slide joint `button_slide`"
        " (`SPRING`, 300 N/m; a stiff limit at `TRAVEL`, `12 mm`, as the hard stop). Cap and base do not collide with each other (an explicit contact"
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
    # docs/policy.md, the Variants list
    "policy-fresh-expert": Line(
        ("fresh-every-weight", "fresh-expert"),
        "- `finetune` from a stage-2/3 checkpoint uses L_act only; `--keep-uvmc` keeps L_uvmc (the targets come from"
        " the stage-1 checkpoint the source run names). It normalizes with the fine-tuning data's statistics (stored"
        " in the new checkpoint); new words in its instructions fall back to character trigrams, since the vocabulary"
        " is the source's. `--fresh-expert` loads every weight but the action expert's, which starts fresh (seeded by"
        " `--seed`): a deviation from the paper's stage 3 (all weights), kept as an option because from the shipped"
        " base it took press_button from {fresh-every-weight:pooled} ({fresh-every-weight:measured}) to"
        ' {fresh-expert:pooled} ({fresh-expert:measured}), one training seed each (docs/base-model.md, "Why a fresh'
        ' action expert"); `xr1 demo` uses it.',
    ),
    # docs/demo.md
    "demo-fresh-expert": Line(
        ("fresh-every-weight", "fresh-expert"),
        "- **A fresh action expert** (`finetune --fresh-expert`): fine-tuning every weight of the base, the paper's"
        " stage 3, gave {fresh-every-weight:seeds} on press_button where a fresh expert gave {fresh-expert:seeds}"
        ' (one training seed each, 1,000 steps, `replan:10`; {fresh-expert:measured}; docs/base-model.md, "Why a'
        ' fresh action expert").',
    ),
    "demo-freeze-stem": Line(
        (
            "train-throughput",
            "demo-press-button",
            "freeze-press-button-stem-trained",
            "freeze-pick-place-stem-frozen",
            "freeze-pick-place-stem-trained",
        ),
        "- **A frozen image stem for press_button only** (`--freeze-stem`): each frame goes through the base's stem"
        " once, before the first step. With the other training-speed changes stage 3 runs at"
        " {train-throughput:result} the samples/s of commit d2c9ca4 ({train-throughput:measured}; docs/policy.md), at"
        " no significant cost on press_button ({demo-press-button:pooled} frozen against"
        " {freeze-press-button-stem-trained:pooled} trained); on pick_place it cost most of the success"
        " ({freeze-pick-place-stem-frozen:seeds} frozen against {freeze-pick-place-stem-trained:seeds} trained),"
        " because the grasp needs features trained on the cube.",
    ),
    "demo-limits": Line(
        ("task-pick-place", "task-stack", "task-handover", "task-pick-place-6000"),
        "- **pick_place, stack and handover stay below 80 %** ({task-pick-place:result}, {task-stack:result} and"
        " {task-handover:result}, the table above). pick_place's first grasp lands 2-3 cm beside the cube (a 4.5 cm"
        " cube is ~5 px in the 96-px front camera); stack's failures run out the 20 s limit near the cubes. Twice"
        " the steps gave pick_place {task-pick-place-6000:seeds} at 6,000 steps ({task-pick-place-6000:cell.vs_3000}"
        " against 3,000 steps, paired, one training seed; {task-pick-place-6000:measured}), at"
        " {task-pick-place-6000:cell.cpu}: over the 30 CPU-minute goal.",
    ),
    # docs/deploy.md
    "deploy-replan50": Line(
        ("chunking-pick-place-replan50",),
        "(paired bootstrap over checkpoints and seeds; `replan:50`, whole chunks open loop, on the pick_place"
        " checkpoints: {chunking-pick-place-replan50:seeds}, guided minus it {chunking-pick-place-replan50:result};"
        " {chunking-pick-place-replan50:measured}.) The open_drawer row was measured on the seeds the held-out"
        " comparison of docs/base-model.md reports, so that comparison is not independent of this choice of default.",
    ),
    "deploy-expert-reach": Line(
        ("expert-reach-press-button",),
        "The scripted expert's `reach_mm` on press_button is about {expert-reach-press-button:result} (the"
        " end-effector point sits above the fingertips; {expert-reach-press-button:measured}).",
    ),
    "can-vs-sim": Table(
        (
            "can-vs-sim-expert-sim",
            "can-vs-sim-expert-virtual",
            "can-vs-sim-expert-slcan",
            "can-vs-sim-tiny-sim",
            "can-vs-sim-tiny-virtual",
            "can-vs-sim-tiny-slcan",
        ),
        (
            field("source"),
            field("backend"),
            Column("successes, seeds 100000–100003", lambda r, link: per_seed(r)),
            Column("cycle p50 / p99 [ms]", lambda r, link: f"{num(r['result']['value'])} / {r['cells']['p99']}"),
            field("missed", "missed deadlines"),
            field("wall", "wall [s]"),
            measured_column(),
        ),
    ),
    "can-vs-sim-notes": Line(
        ("can-vs-sim-tiny-sim", "can-vs-sim-tiny-virtual"),
        "The CAN runs are real time (20 Hz); sim runs as fast as it can. The tiny policy succeeds nowhere (a"
        " smoke-size model), so it measures the loop, not the policy. Its sim p99 of"
        " {can-vs-sim-tiny-sim:cell.p99} ms is torch using every core of a busy machine; `--backend can` leaves one"
        " core to the servo and bus threads (`reserve_core`), which made one prediction take"
        " {can-vs-sim-tiny-virtual:cell.predict_can} instead of {can-vs-sim-tiny-virtual:cell.predict_before}.",
    ),
    # docs/robot-interface.md
    "sim-speed": Line(
        ("sim-step-physics", "sim-step"),
        "Speed (EGL software rendering): physics {sim-step-physics:result} per control step,"
        " {sim-step-physics:cell.render} with one 96×96 camera rendered ({sim-step-physics:measured}; another run:"
        " {sim-step:result} with the camera, {sim-step:measured}); `MUJOCO_GL=egl .venv/bin/python"
        " benchmarks/sim_step.py`.",
    ),
    "observe-at-the-tick": Line(
        ("leader-observe-after-act",),
        "- Joint targets are held for one control period, `1 / control_hz` [s]. The sim clips them to the joint"
        " limits, writes them to the arm's position actuators, maps the gripper command with `Gripper.to_joint` (0 →"
        " `open`, 1 → `closed` [m]) and advances `round(control_period / timestep)` physics substeps. A hardware"
        " backend sends the command and returns; the control loop paces it. So a real-time loop observes at the end of"
        " the period (after its sleep), not right after `act()`: there a CAN robot has not moved yet, and the next"
        " prediction would see the state from before the command (deploy's loop and leader-arm recording both do"
        " this; on emulated Piper followers observing right after `act()` recorded a follower"
        " {leader-observe-after-act:result} behind the leader one frame later, observing at the tick"
        " {leader-observe-after-act:cell.at_tick}; {leader-observe-after-act:measured}).",
    ),
    # docs/recording.md
    "experts-success": Line(
        ("experts-solved", "experts-rate", "experts-rate-render"),
        "Measured success: {experts-solved:pooled} — every one of the 24 robot × task pairings over seeds 0–99"
        " (`.venv/bin/python benchmarks/experts.py --seeds 100`, {experts-solved:measured}; no rendering:"
        " {experts-rate:result} per pairing, {experts-rate:measured}; with 96×96 images, as recorded,"
        " {experts-rate-render:result}, rendering dominating: `benchmarks/experts.py --seeds 5 --render 96`,"
        " {experts-rate-render:measured}).",
    ),
    # docs/hardware.md
    "press-button-cap-contact": Line(
        ("press-button-contact-force",),
        "The press_button rows found a bug in the task's model, not the motors: the button's cap collided with its own"
        " base (the base is welded to the world, so MuJoCo does not filter that parent–child contact), and pressing 6"
        " mm meant pushing the cap ~1 cm into that contact, ~{press-button-contact-force:result} at the fingers"
        " ({press-button-contact-force:measured}). The simulation's position servos (kp 4000, 150 N·m) pushed"
        " through; a DM8009 (TMAX 54 N·m, ~20 of them taken by the arm's weight) cannot, at any kp the protocol"
        " allows (kp 500: 3.4–4.8 mm). The task now excludes that contact and makes its 12 mm travel limit a stiff"
        " stop (`xr1cli/sim/tasks/press_button.py`); the expert presses on all three paths — and only with the"
        " feed-forward. (The sim's stiffer servo still sinks the cap ~4 mm past the stop; the motors stop at it.)",
    ),
    "feedforward-sag": Line(
        ("feedforward-sag-kp80",),
        "A motor in MIT mode applies `tau = kp (q_des − q) + kd (dq_des − dq) + tau_ff`. With `tau_ff = 0` the arm's"
        " weight is carried by the position error alone: it sags until `kp · error` equals the gravity torque (on the"
        " emulated ur5e at the old kp 80: ~{feedforward-sag-kp80:result} at the shoulder and elbow,"
        " {feedforward-sag-kp80:cell.torque} / 80 N·m/rad; {feedforward-sag-kp80:measured}). Arms built on these"
        " motors (OpenArm, LeRobot's Damiao arms) send a gravity-compensation torque, and so does `CanRobot`:",
    ),
    "feedforward-cost": Line(
        ("feedforward-cost",),
        "The feed-forward costs about {feedforward-cost:result} a cycle for 16 motors (the median; p99"
        " {feedforward-cost:cell.p99}; `benchmarks/can_cycle.py`, {feedforward-cost:measured}).",
    ),
    "can-vs-sim-expert-intro": Line(
        ("can-vs-sim-expert-tracking",),
        "Measured on the emulated ur5e, scripted expert, seeds 100000–100003 (`benchmarks/can_vs_sim.py --task T"
        " --episodes 4`; joint tracking within ~{can-vs-sim-expert-tracking:result} while it runs,"
        " {can-vs-sim-expert-tracking:measured}):",
    ),
    "can-vs-sim-policy-intro": Line(
        ("can-vs-sim-policy-sim",),
        "The same trained policy on the three paths (the `make demo` checkpoint of 2026-12-12,"
        " {can-vs-sim-policy-sim:cell.checkpoint_eval} in its own 50-seed evaluation; `benchmarks/can_vs_sim.py"
        " --task press_button --no-expert --checkpoint demo_out/finetune --episodes 20`, same seeds 100000–100019,"
        " with `xr1 bench` running beside it):",
    ),
    "can-vs-sim-policy": Table(
        ("can-vs-sim-policy-sim", "can-vs-sim-policy-virtual", "can-vs-sim-policy-slcan"),
        (
            field("backend"),
            Column("successes", lambda r, link: per_seed(r)),
            Column("rate (95 % interval)", lambda r, link: format_result(r["result"])),
            Column("cycle p50 / p99 [ms]", lambda r, link: f"{r['cells']['p50']} / {r['cells']['p99']}"),
            field("missed", "missed deadlines"),
            field("wall", "wall [s]"),
            measured_column(),
        ),
    ),
    "can-vs-sim-policy-notes": Line(
        ("can-vs-sim-policy-sim", "can-vs-sim-policy-virtual", "can-vs-sim-policy-slcan"),
        "Within noise of each other on every path. The seeds that succeed differ (sim"
        " {can-vs-sim-policy-sim:cell.succeeded}; virtual {can-vs-sim-policy-virtual:cell.succeeded}; slcan"
        " {can-vs-sim-policy-slcan:cell.succeeded}): the motors track the policy's targets through PD gains,"
        " feed-forward and a real-time loop, not the simulation's ideal servo, so a marginal policy's rollouts"
        " diverge; the CAN runs are paced to the wall clock (the missed deadlines are chunk predictions while other"
        " work held both cores; the motors keep being served by the servo thread meanwhile).",
    ),
    "silence-measured": Table(
        ("lossy-bus-simulated", "silence-mute-simulated", "lossy-bus-mutes"),
        (field("label", "case (100 Hz servo, defaults)"), field("result"), field("where"), measured_column()),
    ),
    "lossy-bus-intro": Line(
        ("lossy-bus-tiny-5",),
        "Emulated 60 s runs are limited by the machine, not by the rule: on the shared 2-core machine (load average"
        " {lossy-bus-tiny-5:cell.load} while measuring the first two rows) the in-process emulator itself went"
        " unscheduled for {lossy-bus-tiny-5:cell.unscheduled} now and then, and that *is* a silent motor. Measured"
        " there with `benchmarks/lossy_bus.py` (60 s deploy loop, realtime):",
    ),
    "lossy-bus": Table(
        (
            "lossy-bus-tiny-5",
            "lossy-bus-ur5e-0",
            "lossy-bus-ur5e-5-load6",
            "lossy-bus-ur5e-5-load5",
            "lossy-bus-ur5e-5-idle",
            "lossy-bus-ur5e-5-load11",
            "lossy-bus-ur5e-5-load13",
        ),
        (
            field("run"),
            field("rule", "this rule"),
            field("former", "the former rule (trip after `feedback_timeout` without fresh feedback)"),
            measured_column(),
        ),
    ),
    "lossy-bus-notes": Line(
        ("lossy-bus-ur5e-5-idle", "lossy-bus-ur5e-5-load13"),
        "So the 60 s target is met on the simulated bus (deterministic) and in every emulated run on a machine that is"
        " not overloaded (three of three, two of them at load 2-3); the emulated"
        " runs that tripped did so at load 6-13, where the emulator thread itself goes unanswered for"
        " {lossy-bus-ur5e-5-load13:cell.unanswered} — which a real motor would not, and which is the rule working: a"
        " motor whose replies stop for `2N − 1` cycles (`90 ms`) is disabled. Reproduce:"
        " `{lossy-bus-ur5e-5-idle:command}`.",
    ),
    "fault-campaign": Table(
        tuple(
            f"fault-campaign-{r}"
            for r in (
                "agilex-dual-shipped",
                "agilex-dual-widened",
                "agilex-dual-strict-widened",
                "ur5e-shipped",
                "ur5e-widened",
            )
        ),
        (
            field("robot"),
            field("controller"),
            field("timeouts"),
            field("cycles"),
            field("trips"),
            field("lines", "trip lines"),
            field("named"),
            field("rearms", "re-arms ran / refused / aborted"),
            field("unplanned", "unplanned trips"),
            field("frames", "frames sniffed"),
            field("violations"),
            measured_column(),
        ),
    ),
    "fault-timing": Table(
        tuple(
            f"fault-timing-{r}"
            for r in (
                "piper-reported",
                "piper-silence",
                "piper-stall",
                "damiao-reported",
                "damiao-silence",
                "damiao-stall",
            )
        ),
        (
            field("fault", "backend, fault"),
            field("bound", "bound (shipped `hardware.toml`)"),
            field("guard", "guaranteed by"),
            Column(
                "measured worst (the campaign above, shipped timeouts)",
                lambda r, link: (
                    f"trip {r['cells']['trip']}, motors safe {format_result(r['result'])}"
                    f" ({r['cells']['faults']} faults)"
                ),
            ),
            measured_column(),
        ),
    ),
    "fault-timing-notes": Line(
        (
            "fault-timing-damiao-stall",
            "fault-timing-damiao-silence",
            "fault-timing-piper-reported",
            "fault-campaign-agilex-dual-strict-widened",
        ),
        "Read with it: a Damiao host stall trips the robot only when the host runs again"
        " ({fault-timing-damiao-stall:cell.trip} = the campaign's `300 ms` stall), but the motors were safe after their"
        " own `can_timeout` (`100 ms`); a silent Damiao motor hears no disable either and stops by the same timeout"
        " ({fault-timing-damiao-silence:result}), the others are disabled at the trip (≤"
        " {fault-timing-damiao-silence:cell.trip}). Every Piper fault had both arms safe within"
        " {fault-timing-piper-reported:result} of the fault (the worst, an over-temperature, when the host ran late:"
        " the same fault took {fault-timing-piper-reported:cell.other} in its other cycles). In one cycle against the"
        " strict controller, late feedback was preceded by a starved host: the watchdog tripped first and said so"
        ' ("named" {fault-campaign-agilex-dual-strict-widened:cell.named} of'
        " {fault-campaign-agilex-dual-strict-widened:cell.cycles}).",
    ),
    "host-stall": Line(
        ("host-stall-gaps",),
        "The host's own scheduling is not the motors' fault. On the shared 2-core machine these tests run on, the whole"
        " process (servo thread and in-process emulator alike) was left unscheduled for up to"
        " ~{host-stall-gaps:result} ({host-stall-gaps:cell.gaps}, load average {host-stall-gaps:cell.load};"
        ' {host-stall-gaps:measured}). With a pure wall-clock rule ("no fresh feedback for `50 ms`") every such stall'
        " tripped the robot, blaming whichever motor was checked first. So a motor counts as silent only after"
        " `feedback_timeout` **and** `ceil(feedback_timeout × servo_hz)` consecutive cycles in which it was asked"
        " without any answer (the silence rule above): a stall is one late cycle, not five. A motor that really stops"
        " answering trips the robot as before (5 cycles = `50 ms` at `servo_hz = 100`); if the host itself runs"
        " slower, detection stretches with it (at 20 Hz: `250 ms`), while commands keep going to that motor.",
    ),
    "can-bus-cost": Line(
        ("can-cycle",),
        "On a 1 Mbit/s bus a command + reply takes about `0.11–0.13 ms` of bus time per motor (two 8-byte frames): 14"
        " motors cap at about `530–640 Hz`. Measured: one servo cycle of 14 motors on python-can's `virtual` bus,"
        " {can-cycle:result} ({can-cycle:measured}; `benchmarks/can_cycle.py`). One bus per robot is supported;"
        " robots wired to two buses need two `CanRobot`s or a multi-bus transport (not built).",
    ),
    # docs/piper.md
    "slcan-hosts": Line(
        ("slcan-read", "slcan-read-python-can-loaded"),
        '**SLCAN hosts.** An `interface = "slcan"` bus is opened as `BufferedSlcanBus` (`hardware/bus/slcan.py`):'
        " python-can's slcan bus with one change, reading everything the port holds at once instead of one byte per"
        " call. python-can's reader tops out at {slcan-read:cell.python_can} with nothing else running here"
        " (~{slcan-read-python-can-loaded:result} at load 7, {slcan-read-python-can-loaded:measured}) and spends"
        " {slcan-read:cell.python_can_cpu} of CPU per frame over `socket://`: the Cobot Magic's two arms send `2 × 17`"
        " frames per `5 ms` = `6,800 frames/s` into one process, which would need {slcan-read:cell.python_can_load}"
        " CPU-seconds per second. The buffered one reads ~{slcan-read:result} at {slcan-read:cell.cpu} per frame"
        " ({slcan-read:cell.core} of a core for both arms), splitting everything one read brought in into lines at"
        " once (`benchmarks/slcan_read.py`, {slcan-read:measured}: {slcan-read:cell.ratio} in one run). Across"
        " processes:",
    ),
    "piper-slcan-handover": Line(
        ("piper-slcan-handover",),
        "The scripted handover succeeded **{piper-slcan-handover:seeds} at the shipped timeouts** this way (seeds"
        " 100000-100007, `hardware.toml` as shipped: `feedback_timeout` `50 ms`, `stream_timeout` `70 ms`;"
        " {piper-slcan-handover:measured}), as in simulation; `tests/hardware/test_piper_slcan.py` runs one episode."
        " (The trip at these timeouts on 2026-12-18 (commit 05ac8b9), in the second episode, was the emulator's scene"
        " reset: the other process sent no feedback while it reset, and the host counted that as a silent arm."
        " `CanRobot.reposition` now stays paused until feedback is back,"
        " `test_feedback_that_pauses_after_a_reset_is_not_a_silent_arm`.)",
    ),
    "piper-press-button-intro": Line(
        ("piper-press-button",),
        "**A trained policy on the emulated arms**: the shipped `xr1-sim-base` fine-tuned on the 60 press_button"
        " demonstrations of agilex_dual it was pretrained with, with a fresh action expert as `xr1 demo` does (`xr1"
        " finetune --from checkpoints/xr1-sim-base --fresh-expert --data press_button-agilex_dual --steps 1500 --seed"
        " 0`: {piper-press-button:cell.train_cost}), then deployed on the same 20 unseen seeds (100000-100019,"
        " `replan:10`) in simulation and on the emulated Piper arms at the shipped timeouts (`xr1 deploy --backend"
        " can --emulate`; machine otherwise idle):",
    ),
    "piper-press-button": Table(
        ("piper-press-button-sim", "piper-press-button"),
        (
            field("backend"),
            Column("success (95 % interval)", lambda r, link: pooled(r)),
            field("reach", "median reach"),
            field("paired", "paired with sim"),
            measured_column(),
        ),
    ),
    "piper-press-button-notes": Line(
        ("piper-press-button", "piper-press-button-rerun"),
        "No trip in 20 episodes; control cycle median {piper-press-button:cell.p50}, p99 {piper-press-button:cell.p99}"
        " (the first inference of each episode). Rerun with a training job beside it, the same command tripped once,"
        " in episode 9: no fresh feedback from arm 'right' for `feedback_timeout` (`50 ms`)"
        " ({piper-press-button-rerun:seeds} until then; {piper-press-button-rerun:measured}). In-process emulation"
        " runs the two emulated arms, the MuJoCo scene and the policy in one process on the two cores, so at the"
        " shipped timeouts it needs an otherwise idle machine (the tests widen them to `1 s`).",
    ),
    "leader-emulate": Line(
        ("leader-tracking-sim",),
        "- **`--emulate`**: per leader, a `PiperLeaderEmulator` on a private in-process `virtual` bus sends"
        " 0x155-0x157 + 0x159 every `5 ms` (`LEADER_PERIOD`), replaying the task's **scripted expert** for the"
        " trial's seed (its actions, computed open-loop from the reset scene, interpolated linearly between control"
        " steps; the gripper command as the leader's stroke). A leader-teleop recording of the emulated leaders"
        " therefore performs the task: {leader-tracking-sim:cell.episodes} episodes successful (press_button seeds 0-3"
        " and 0 again, pick_place 0-1, handover 0-1; {leader-tracking-sim:measured}).",
    ),
    "leader-tracking": Line(
        ("leader-tracking-sim", "leader-tracking-sim-beside-training"),
        "**Tracking, measured** (`tests/teleop/test_leader_teleop.py`, `--emulate`, 9 episodes of press_button,"
        " pick_place, handover; joints only, after the first `0.5 s`; {leader-tracking-sim:measured}): every recorded"
        " action lies within {leader-tracking-sim:cell.action} of the replayed expert trajectory"
        " ({leader-tracking-sim-beside-training:result} with two trainings running beside the test,"
        " {leader-tracking-sim-beside-training:measured}: a stalled loop sees the leader several samples on and the"
        " rate limit spreads the catch-up; pinned: 0.06 rad, `ON_TRAJECTORY`, while a swapped arm, joint or gripper"
        " mapping is 0.1-1 rad off); the follower's joint positions one frame later are within"
        " **{leader-tracking-sim:result}** of the leader angles of a frame (pinned: 0.05 rad, `LAG1_BOUND`); at the"
        " same frame within {leader-tracking-sim:cell.same_frame} (pinned: 0.15 rad, `SAME_FRAME_BOUND`; this"
        " includes one control period of leader motion, up to ~2 rad/s × `50 ms`). The leader reading lags the replay"
        " by ~{leader-tracking-sim:cell.lag} (frame age + scheduling).",
    ),
    "leader-tracking-can": Line(
        ("leader-tracking-can-inprocess", "leader-tracking-can-slcan", "can-reset-pre-reset-feedback"),
        "**On CAN followers** (`--backend can --emulate`, emulated Piper arms, two trainings beside them; joints only,"
        " after the first `0.5 s`): in process, press_button seeds 0-4: {leader-tracking-can-inprocess:cell.episodes}"
        " successful, every recorded action within {leader-tracking-can-inprocess:cell.action} of the replayed"
        " expert, the follower's joints two frames after a leader reading within"
        " {leader-tracking-can-inprocess:result} of it (pinned: `0.1 rad`, `CAN_LAG2_BOUND`), at the same frame"
        " within {leader-tracking-can-inprocess:cell.same_frame} (pinned: `0.25 rad`, `CAN_SAME_FRAME_BOUND`); one"
        " frame later {leader-tracking-can-inprocess:cell.one_frame}, four times the simulated follower's, because a"
        " CAN arm's setpoint is ramped over the period after `act()` and the joints follow on the arm's own servo"
        " ({leader-tracking-can-inprocess:measured}). Across processes (followers in `xr1 hw emulate` over SLCAN,"
        " `--emulator-control`, `1 s` timeouts): {leader-tracking-can-slcan:cell.episodes} successful, on the"
        " expert's trajectory within {leader-tracking-can-slcan:cell.action}, two frames later within"
        " {leader-tracking-can-slcan:result}, same frame {leader-tracking-can-slcan:cell.same_frame}"
        " ({leader-tracking-can-slcan:measured}). (Building this found a bug in the emulated scene's reset: the first"
        " observation after it could still carry the arms' pre-reset feedback, {can-reset-pre-reset-feedback:result}"
        " off for {can-reset-pre-reset-feedback:cell.duration}, so the expert, and a deployed policy's first chunk,"
        " planned from the old pose ({can-reset-pre-reset-feedback:record}); `CanRobot.reposition` now waits for"
        " feedback at the reset pose, `test_the_first_observation_after_a_reset_is_at_the_reset_pose`.)",
    ),
    # docs/results.md
    "results-limits": Line(
        ("freeze-pick-place-stem-frozen", "task-pick-place-6000", "task-stack"),
        "**Not reached:** >= 80 % on pick_place, stack and handover. pick_place's first grasp lands 2-3 cm beside the"
        " cube (a 4.5 cm cube is ~5 px in the 96-px front camera) and its image stem must train"
        " ({freeze-pick-place-stem-frozen:seeds} with `--freeze-stem`, {freeze-pick-place-stem-frozen:measured});"
        " twice the steps gave {task-pick-place-6000:pooled}, {task-pick-place-6000:cell.vs_3000}, at"
        " {task-pick-place-6000:cell.cpu}, over the 30 CPU-minute goal, so the budget stays 3,000 steps"
        " ({task-pick-place-6000:measured}). stack's failures run out the 20 s limit near the cubes (median closest"
        " approach {task-stack:cell.approach}). What would move them: more steps, a larger front camera (which needs a"
        " base pretrained at that size), a second pretraining seed per base.",
    ),
    "curve-wall": Line(
        ("curve-xr1-1000", "demo-press-button"),
        "`benchmarks/learning_curve.py --seeds 0 1 2 --keep-every 200` runs the demo's own commands from"
        " `checkpoints/xr1-sim-base` and from `checkpoints/xr1-sim-base-nouvmc` (the same policy pretrained"
        " identically without UVMC), keeps every 200th stage-3 step and deploys each on the same 50 seeds; x ="
        " stage-3 wall time on both cores, from the command's launch to the checkpoint's save (so"
        " {curve-xr1-1000:cell.wall} at step 1,000 includes start-up, data loading and the stem's one pass; stage 3"
        " alone inside `make demo` is {demo-press-button:cell.wall}). Data: `docs/learning_curve.json`.",
    ),
    "scratch-pick-place-replan50": Line(
        ("scratch-pick-place-replan50",),
        "pick_place hovers over the cube: each re-planned chunk puts the grasp ~30 steps ahead and `replan:10` runs"
        " only 10 of them; whole chunks (`--chunking replan:50`) grasp in {scratch-pick-place-replan50:cell.grasped}"
        " rollouts but succeed in {scratch-pick-place-replan50:seeds} ({scratch-pick-place-replan50:measured}). The"
        " re-planning that continues the last chunk (`guided:10`, docs/deploy.md) came out of this.",
    ),
    # docs/base-model.md
    "base-model-nouvmc": Line(
        ("curve-nouvmc-1000", "curve-gap-1000", "curve-gap-train-stem"),
        "**From the no-UVMC base** (the demo's learning curve, `docs/learning_curve.png`): `xr1 demo --uvmc none`'s"
        " recipe (`--freeze-stem`, 1,000 steps) gives {curve-nouvmc-1000:seeds} for training seeds 0-2"
        " ({curve-nouvmc-1000:pooled}; {curve-nouvmc-1000:measured}) where the XR-1 base gives the `make demo` row"
        " above on the same seeds: {curve-gap-1000:result} paired; with the stem trained (seed 0)"
        " {curve-gap-train-stem:cell.nouvmc} vs {curve-gap-train-stem:cell.xr1} ({curve-gap-train-stem:measured}). One"
        " pretraining run per base, and the two differ by the UVMC targets and by the stage-1-initialised expert the"
        " XR-1 base was pretrained with.",
    ),
    "base-model-every-weight": Line(
        ("scratch-press-button",),
        "Fine-tuning every weight of the base, the paper's stage 3 (`xr1 demo` without `--fresh-expert`, seed 0: the"
        " first row below), did worse on press_button than the three-stage recipe, which gives"
        " {scratch-press-button:pooled} ({scratch-press-button:measured}): the base start was worse than a fresh one,"
        " on a task that is in its data. Which part of the base does it: copies of `xr1-sim-base` with one part"
        " re-initialized (seeded fresh weights), each fine-tuned exactly as `xr1 demo` does (the same 100"
        " demonstrations, 1,000 steps, seed 0), 50 unseen seeds (one training seed per row, two to four runs side by"
        " side):",
    ),
    "base-model-training": Line(
        ("base-train-codes", "base-train-xr1", "base-train-nouvmc"),
        "Mixture weights are 1 per folder (each folder an equal share of the batches, whatever its size). Stage 1 600"
        " steps, {base-train-codes:result}; XR-1 stage 2 {base-train-xr1:result}; no-UVMC stage 2"
        " {base-train-nouvmc:result}; wall {base-train-codes:cell.wall} / {base-train-xr1:cell.wall} /"
        " {base-train-nouvmc:cell.wall} with up to six training jobs side by side ({base-train-xr1:measured}). Figures"
        " of each run are in its model card.",
    ),
    # docs/bench.md
    "bench-quick-time": Line(
        ("bench-quick-time",),
        "The `--quick` row's time, measured once: **{bench-quick-time:result}** of wall time"
        " ({bench-quick-time:cell.cpu}, XR-1 + baseline; {bench-quick-time:measured}).",
    ),
    "bench-why-open-drawer": Line(
        ("scratch-press-button", "scratch-baseline-press-button"),
        "`--jobs N` runs up to N training seeds side by side, each in a process of its own with one torch thread (on 2"
        " cores, `--jobs 2`) and its own log (`OUT/logs/seed-S.log`; the parent prints each seed's current step): the"
        " recordings come first and are shared, everything after them belongs to one training seed and its own"
        " folders. Why the standard suite is open_drawer and not press_button: the demo's three-stage recipe (`xr1"
        " demo --from-scratch`) already gives press_button {scratch-press-button:pooled} for XR-1 and"
        " {scratch-baseline-press-button:pooled} for the baseline ({scratch-baseline-press-button:measured}), so no gap"
        " could show there; why 300 stage-1 steps: with 60 the codes hardly train (docs/stage1.md).",
    ),
    "bench-standard-run": Line(
        ("bench-standard-time",),
        "`{bench-standard-time:command}` at commit `{bench-standard-time:commit}` (the detached-alignment stage 1), the"
        " 2-core, 24 GiB, no-GPU development VM, one torch thread per training seed, the two seeds side by side; for"
        " most of the run a `codes analyse`, a helper's tests and the test suite ran beside it. Wall time"
        " **{bench-standard-time:cell.wall}** (`time`: {bench-standard-time:cell.time}, peak RSS"
        " {bench-standard-time:cell.rss}) for the six rows (recording {bench-standard-time:cell.recording}, stage 1"
        " {bench-standard-time:cell.stage1} per seed, then {bench-standard-time:cell.per_method} per method and seed;"
        ' {bench-standard-time:record}). The row "baseline + stage-1 expert" was added after this run showed the'
        " question it answers; it was trained with the same commands by hand (`pretrain --uvmc none --codes"
        " codes-seed-S`, then the same stage 3 and deploy) into the bench folder, and is a bench row from now on. ur5e"
        " x open_drawer, 150 scripted demonstrations, stage 1 / 2 / 3 = 300 / 100 / 1000 steps, training seeds 0 and"
        " 1, the same unseen evaluation seeds 100000-100049 for every run:",
    ),
    "bench-findings": Line(
        ("bench-xr1", "bench-baseline", "bench-baseline-stage1-expert", "bench-dt"),
        "- **XR-1 is ahead of the no-UVMC baseline** ({bench-xr1:result} vs {bench-baseline:result}, a difference of"
        " {bench-xr1:cell.vs_baseline} points) — but the interval, bootstrapped over only two training seeds, includes"
        " zero: XR-1's two seeds gave {bench-xr1:seeds}.\n\n"
        "- **The gain is not UVMC's.** The baseline given XR-1's one other advantage — its action expert initialised"
        " from the stage-1 motion decoder, which has trained 300 steps on the same demonstrations — and no L_uvmc"
        " reaches **{bench-baseline-stage1-expert:result}** ({bench-baseline-stage1-expert:seeds}), ahead of every"
        " UVMC row. Against that control, XR-1 is **{bench-xr1:cell.vs_control} points**. That does not show that"
        " L_uvmc costs success: **DT** (below) has L_uvmc in every step *and* the stage-1 expert and is within noise"
        " of the control. What it shows is that the expert's initialisation is a large effect on its own, and that"
        " XR-1's lead over the plain baseline cannot be credited to UVMC (the 2 x 2 below separates them). Every UVMC"
        " row (motion-only, vision-only, w/o alignment, XR-1) is between the plain baseline and the control. **DT**"
        " (Table 5: the stage-1 checkpoint straight to the task data with L_uvmc + L_act, 1,100 steps, no stage 2)"
        " reaches {bench-dt:result}, within noise of the control ({bench-dt:cell.vs_control}): it too has the stage-1"
        " expert.",
    ),
    # the model cards
    "base-card-training": Line(
        ("base-train-xr1",),
        "- Stage 2: `xr1 pretrain --codes ../xr1-sim-codes --preset cpu --steps 2000 --seed 0` (batch 16, lr 3e-4,"
        " cosine; the action expert initialised from stage 1's motion decoder): {base-train-xr1:result}"
        " ({base-train-xr1:cell.wall} wall with other training jobs beside it), peak RSS {base-train-xr1:cell.rss};"
        " 32,000 samples = 0.15 passes over the mix. Final (step 2000): {base-train-xr1:cell.final}.\n\n"
        "- Machine: the 2-core, 24 GiB, no-GPU development VM, {base-train-xr1:measured}, one torch thread per run.",
    ),
    "base-card-limits": Line(
        (
            "fresh-every-weight",
            "fresh-expert",
            "freeze-pick-place-stem-frozen",
            "freeze-pick-place-stem-trained",
            "task-stack",
            "task-handover",
        ),
        "- **Fine-tuning every weight** (the paper's stage 3) reached {fresh-every-weight:seeds} on press_button where a"
        " fresh expert reached {fresh-expert:seeds} (docs/base-model.md; {fresh-every-weight:measured} and"
        " {fresh-expert:measured}); hence `--fresh-expert`. `--freeze-stem` is right for press_button (the `make demo`"
        " row above) and wrong for pick_place ({freeze-pick-place-stem-frozen:seeds} against"
        " {freeze-pick-place-stem-trained:seeds} with the stem trained; {freeze-pick-place-stem-frozen:measured} and"
        " {freeze-pick-place-stem-trained:measured}).\n\n"
        "- pick_place, stack and handover stay below 80 % at their budgets (pick_place: the table above; stack"
        " {task-stack:pooled}, handover {task-handover:pooled}); 96-px cameras limit precise grasps.",
    ),
    "nouvmc-card-training": Line(
        ("base-train-nouvmc",),
        "`xr1 pretrain --uvmc none --preset cpu --steps 2000 --seed 0` (batch 16, lr 3e-4, cosine; a randomly"
        " initialised action expert): {base-train-nouvmc:result} ({base-train-nouvmc:cell.wall} wall with other"
        " training jobs beside it), peak RSS {base-train-nouvmc:cell.rss}. Final (step 2000):"
        " {base-train-nouvmc:cell.final}. Machine: the 2-core no-GPU development VM, {base-train-nouvmc:measured}, one"
        " torch thread.",
    ),
    "codes-card-training": Line(
        ("base-train-codes", "stage1-perplexity"),
        "`xr1 learn-codes --preset cpu --steps 600 --seed 0` on the 12 folders (the alignment gradient detached from"
        " the motion branch, the `cpu` preset's default): {base-train-codes:result} ({base-train-codes:cell.wall} wall"
        " with other training jobs beside it), peak RSS {base-train-codes:cell.rss}, the 2-core no-GPU development VM,"
        " {base-train-codes:measured}. The codebook quantized from step 60. Final: {base-train-codes:cell.final}; last"
        " logged batch motion usage {stage1-perplexity:cell.motion_usage} / perplexity {stage1-perplexity:result},"
        " vision {stage1-perplexity:cell.vision_usage} / {stage1-perplexity:cell.vision_perplexity}.",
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


# What a measured figure looks like: a time (``12 ms``, ``30 µs``, ``1.3-1.6 s``), a rate, a size, a length
# (``12 mm``, ``2-3 cm``), an angle (``0.3 rad``), a count of successes, a ratio, a force, a percentage. Not the
# level of a confidence interval ("95 % CI", "95 % interval"), not a torque gain ("80 N·m/rad"), not a speed
# ("5 cm/s", "0.3 rad/s"), not "2 x 2". A setting, a limit or a size defined in code is written as a code span
# (`` `4.5 cm` ``), which is not prose.
FIGURE = re.compile(
    r"(?<![\w.-])\d(?:[\d,.]*\d)?(?:-\d[\d,.]*)?\s?"
    r"(?:ms|min|frames/s|samples/s|episodes/min|GFLOP/s|GFLOP|MFLOP|MiB|GiB|N(?![/·])|mm|cm|[µμu]s|rad|s)(?![\w/])"
    r"|\b\d+/\d{2,}\b"
    r"|\b\d+(?:\.\d+)?x(?![\w×])"
    r"|(?<![\w.-])\d+(?:\.\d+)?\s?%(?!\s?(?:CI|interval|confidence)\b)"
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
    """One line per file whose generated tables differ from its records, and per figure written by hand outside
    its records blocks (empty when all agree). Every file of :func:`doc_files` is read for both."""
    records = load_records(records_dir or root / "records")
    problems = []
    for rel in doc_files(root):
        text = (root / rel).read_text()
        if render_text(text, rel, records, root) != text:
            names = [m["name"] for m in BEGIN.finditer(text)]
            problems.append(f"{rel}: tables {', '.join(names)} differ from records/ (python -m xr1cli.records render)")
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
