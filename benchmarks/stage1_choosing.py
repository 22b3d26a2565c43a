"""Stage-1 choosing runs: one `xr1 learn-codes` recipe on a task mix, then its codes on fresh episodes.

    .venv/bin/python benchmarks/stage1_choosing.py --out runs/K15 --steps 300 -- --context-drop 0.75 --vq-beta 0.05
    .venv/bin/python benchmarks/stage1_choosing.py --smoke

The mix is the four ur5e tasks (press_button, pick_place, stack, open_drawer), ``--demos`` scripted episodes each
from seed 0; the fresh episodes are press_button from seed 300000 (no training data used them). Everything after
``--`` goes to `xr1 learn-codes` as it is. Printed: the run's own code check (its training windows) and the code
check, motion -> vision retrieval and nearest-neighbour phase agreement on the fresh windows (`xr1 codes analyse`);
``--record ID`` writes them as a result record (docs/stage1.md shows them).
"""

from __future__ import annotations

import argparse
import json
import re
import shlex
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._xr1 import in_process, xr1  # noqa: E402

TASKS = ("press_button", "pick_place", "stack", "open_drawer")
FRESH_SEED = 300_000
CHECK = re.compile(
    r"(\d+) of (\d+) positions constant; entries per position (\d+)-(\d+) \(median (\d+)\), perplexity per "
    r"position ([\d.]+); (\d+) distinct"
)


def record_once(folder: Path, task: str, episodes: int, seed: int) -> Path:
    if not (folder / ".done").exists():
        xr1(
            "record",
            "--robot",
            "ur5e",
            "--task",
            task,
            "--episodes",
            episodes,
            "--seed",
            seed,
            "--out",
            folder,
            show=True,
        )
        (folder / ".done").write_text("")
    return folder


def check_cells(lines: list[str]) -> dict[str, str]:
    """{"motion": "0/13, 4-9 (6), 497", "vision[0]": ...} from code-check lines."""
    cells = {}
    for line in lines:
        m = CHECK.search(line)
        if m:
            const, n, lo, hi, median, _, seqs = m.groups()
            cells[line.split(":")[0].lstrip("- ").strip()] = f"{const}/{n}, {lo}-{hi} ({median}), {seqs}"
    return cells


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    extra = argv[argv.index("--") + 1 :] if "--" in argv else []
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=Path("runs/stage1-choosing"))
    ap.add_argument("--data", type=Path, default=Path("runs/stage1-choosing-data"))
    ap.add_argument("--demos", type=int, default=40)
    ap.add_argument("--fresh", type=int, default=30, help="fresh press_button episodes")
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--record", help="write the result as records/ID.json")
    ap.add_argument("--smoke", action="store_true", help="tiny preset, one episode, a few steps")
    a = ap.parse_args(argv[: argv.index("--")] if "--" in argv else argv)
    if a.smoke:  # everything in a temporary folder, removed at the end
        with tempfile.TemporaryDirectory() as tmp, in_process():
            a.out, a.data = Path(tmp) / "run", Path(tmp) / "data"
            return run(a, extra)
    return run(a, extra)


def run(a: argparse.Namespace, extra: list[str]) -> int:
    tasks, preset = (TASKS[:1], "tiny") if a.smoke else (TASKS, "cpu")
    demos, fresh, steps = (1, 1, 4) if a.smoke else (a.demos, a.fresh, a.steps)
    data = [record_once(a.data / f"{t}-ur5e-{demos}", t, demos, 0) for t in tasks]
    fresh_dir = record_once(a.data / f"fresh-press_button-{fresh}", "press_button", fresh, FRESH_SEED)
    if not (a.out / "code_check.json").exists():
        mix = [x for d in data for x in ("--data", d)]
        xr1("learn-codes", *mix, "--preset", preset, "--steps", steps, "--seed", a.seed, "--out", a.out,
            "--no-progress", *extra, show=True)  # fmt: skip
    from xr1cli.train.code_analysis import analyse_codes

    report = analyse_codes(a.out, [fresh_dir])
    summary = (a.out / "summary.md").read_text().splitlines()
    train_cells = check_cells([ln for ln in summary if ln.startswith("- ")])
    fresh_cells = check_cells(report["code_check_lines"])
    overall = report["retrieval"]["overall"]
    retrieval = next((ln for ln in report["code_check_lines"] if "retrieval" in ln), "")
    print("training windows:", json.dumps(train_cells))
    print("fresh windows:   ", json.dumps(fresh_cells))
    print("  ", retrieval)
    hit, chance = overall.get("vision_matches_motion"), overall.get("chance")
    phase = "-" if hit is None or chance is None else f"{hit:.2f} ({chance:.2f})"
    print(f"   MC->VC same task and phase (chance): {phase}")
    if a.record and not a.smoke:
        from xr1cli.records import write_record

        rate = re.search(r"\(chance [\d.]+, ([\d.]+)x\)", retrieval)
        write_record(
            a.record,
            title=f"stage-1 choosing run {a.record}: learn-codes {' '.join(extra) or '(defaults)'}",
            command="benchmarks/stage1_choosing.py " + shlex.join(sys.argv[1:]),
            result={
                "metric": "fresh front-camera positions constant",
                "value": int(fresh_cells["vision[0]"].split("/")[0]),
                "unit": f"of {fresh_cells['vision[0]'].split('/')[1].split(',')[0]}",
                "low": None,
                "high": None,
                "interval": "one training seed",
            },  # fmt: skip
            training_seeds=[a.seed],
            notes=f"{steps} steps of batch 16, cpu preset, {demos} demos per task; fresh: {report['windows']} windows",
            doc="docs/stage1.md",
            cells={
                "options": " ".join(extra) or "(the defaults)",
                "train_front": train_cells.get("vision[0]", "-"),
                "train_wrist": train_cells.get("vision[1]", "-"),
                "train_motion": train_cells.get("motion", "-"),
                "fresh_front": fresh_cells.get("vision[0]", "-"),
                "fresh_motion": fresh_cells.get("motion", "-"),
                "retrieval": f"{rate.group(1)}x" if rate else "-",
                "phase": phase,
            },
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
