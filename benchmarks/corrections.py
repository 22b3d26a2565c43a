"""Corrections from the expert (DAgger) against more demonstrations, at the same number of episodes.

Both arms fine-tune the shipped base with the task's recipe (`xr1 demo`'s BASE_BUDGETS: steps, --freeze-stem) on
two folders of episodes, the same D scripted demonstrations (seeds 0..D-1) and M more episodes:

- ``demos``: M more scripted demonstrations (seeds D..D+M-1);
- ``corrections``: M corrections, `xr1 record --teleop scripted --policy ROUND0` from seed 1000 on, where ROUND0 is
  the same recipe fine-tuned on the D demonstrations alone (training seed 0).

Each arm is trained with every training seed in ``--seeds`` and deployed on the same evaluation episodes (the
choosing block, 100000..: this decides a recipe); the difference is paired over training seeds and episodes.

Usage: `.venv/bin/python benchmarks/corrections.py --out DIR [--task pick_place] [--demos 100] [--more 50]
[--seeds 0 1] [--episodes 50] [--record ID]`. Every unit is a folder: rerun with the same --out to continue.
`--smoke`: press_button, one demonstration and one correction (taken over after 0.2 s), a few steps, one seed,\nin a temporary folder.
On the 2-core development VM at pick_place's recipe (3,000 steps): about 11 min per fine-tune, 5 per deploy.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._xr1 import deploy_outcomes, in_process, xr1  # noqa: E402
from xr1cli.benchsuite import paired_difference  # noqa: E402
from xr1cli.cli.demo import BASE_BUDGETS  # noqa: E402
from xr1cli.deploy.evaluate import CHOOSING_EVAL_SEED  # noqa: E402
from xr1cli.pipeline import training_done  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
BASE = ROOT / "checkpoints" / "xr1-sim-base"
CORRECTION_SEED = 1000  # below both evaluation blocks, apart from the demonstrations' seeds
ARMS = ("demos", "corrections")


def once(folder: Path, *argv: object) -> Path:
    """Record into ``folder`` unless a finished recording is there (a partial one is recorded again)."""
    if not (folder / ".done").exists():
        shutil.rmtree(folder, ignore_errors=True)
        xr1(*argv, "--out", folder)
        (folder / ".done").write_text("")
    return folder


def finetune(folder: Path, data: list[Path], steps: int, freeze: bool, seed: int) -> Path:
    if not training_done(folder):
        resume = ["--resume"] if (folder / "training_state").exists() else []
        mix = [x for d in data for x in ("--data", d)]
        xr1("finetune", "--from", BASE, "--fresh-expert", *(["--freeze-stem"] if freeze else []), *mix,
            "--steps", steps, "--seed", seed, "--out", folder, "--no-progress", *resume)  # fmt: skip
    return folder


def deploy(ckpt: Path, task: str, episodes: int) -> list[float]:
    out = ckpt / "deploy"
    if not (out / "results.json").exists():
        xr1("deploy", "--checkpoint", ckpt, "--task", task, "--robot", "ur5e", "--episodes", episodes,
            "--seed", CHOOSING_EVAL_SEED, "--videos", 0, "--out", out, "--overwrite")  # fmt: skip
    return deploy_outcomes(out)


def run(
    out: Path, task: str, demos: int, more: int, seeds: list[int], episodes: int, steps: int | None,
    takeover: str | None = None,
) -> dict:  # fmt: skip
    budget = BASE_BUDGETS[task]
    steps = steps or budget.finetune_steps
    rec = ("record", "--robot", "ur5e", "--task", task, "--teleop", "scripted")
    base = once(out / "demos", *rec, "--episodes", demos, "--seed", 0)
    extra = once(out / "more-demos", *rec, "--episodes", more, "--seed", demos)
    round0 = finetune(out / "round0", [base], steps, budget.freeze_stem, 0)
    when = ["--takeover-after", takeover] if takeover else []  # None: the task's default window
    fixes = once(out / "corrections", *rec, "--policy", round0, "--episodes", more, "--seed", CORRECTION_SEED, *when)
    report: dict = {"task": task, "demos": demos, "more": more, "steps": steps, "seeds": seeds, "episodes": episodes,
                    "round0": deploy(round0, task, episodes), "arms": {}}  # fmt: skip
    for arm, second in zip(ARMS, (extra, fixes), strict=True):
        runs = [finetune(out / f"{arm}-seed{s}", [base, second], steps, budget.freeze_stem, s) for s in seeds]
        report["arms"][arm] = [deploy(r, task, episodes) for r in runs]
    report["written"] = {"demos": len(list(extra.glob("*.mcap"))), "corrections": len(list(fixes.glob("*.mcap")))}
    a, b = (np.array(report["arms"][k]) for k in ("corrections", "demos"))
    report["difference"] = paired_difference(a * 100, b * 100)
    return report


def lines(r: dict) -> list[str]:
    d, lo, hi = r["difference"]
    out = [f"{r['task']}: {r['demos']} demonstrations + {r['more']} more episodes, {r['steps']} steps, "
           f"training seeds {r['seeds']}, {r['episodes']} evaluation episodes from seed {CHOOSING_EVAL_SEED}",
           f"  round0 ({r['demos']} demonstrations alone, seed 0): {int(sum(r['round0']))}/{len(r['round0'])}"]  # fmt: skip
    for arm, rows in r["arms"].items():
        per = ", ".join(f"{int(sum(x))}/{len(x)}" for x in rows)
        out.append(f"  + {r['written'][arm]} {arm} (of {r['more']} trials): {per}")
    out.append(f"  corrections - demos: {d:+.1f} points [{lo:+.1f}, {hi:+.1f}] (paired bootstrap)")
    return out


def write(record_id: str, r: dict, argv: list[str]) -> None:
    from xr1cli.records import success_result, write_record

    seeds = f"{CHOOSING_EVAL_SEED}-{CHOOSING_EVAL_SEED + r['episodes'] - 1}"
    first = [int(sum(r["round0"]))]
    write_record(
        f"{record_id}-round0",
        title=f"{r['task']} fine-tuned from xr1-sim-base on {r['demos']} demonstrations alone (the corrections' policy)",
        command="benchmarks/corrections.py " + " ".join(argv),
        training_seeds=[0],
        eval_seeds=seeds,
        counts=[len(r["round0"])],
        successes=first,
        result=success_result(first, [len(r["round0"])]),
        notes=f"{r['steps']} steps, guided:10. The policy that drove the trials the corrections were recorded from.",
        label=f"{r['demos']} demonstrations alone (round0)",
        doc="docs/recording.md",
        cells={"vs_demos": "-"},
    )
    for arm, rows in r["arms"].items():
        succ = [int(sum(x)) for x in rows]
        d, lo, hi = r["difference"]
        write_record(
            f"{record_id}-{arm}",
            title=f"{r['task']} fine-tuned from xr1-sim-base on {r['demos']} demonstrations + {r['more']} {arm}",
            command="benchmarks/corrections.py " + " ".join(argv),
            training_seeds=r["seeds"],
            eval_seeds=seeds,
            counts=[len(x) for x in rows],
            successes=succ,
            result=success_result(succ, [len(x) for x in rows]),
            notes=f"{r['steps']} steps, guided:10. Corrections from round0 ({r['demos']} demonstrations alone, "
            f"{int(sum(r['round0']))}/{len(r['round0'])}), seeds {CORRECTION_SEED}.., {r['written']['corrections']} "
            f"written (more demonstrations: {r['written']['demos']}). Corrections minus demos: {d:+.1f} points [{lo:+.1f}, {hi:+.1f}] (paired bootstrap).",
            label=f"+ {r['more']} {arm}",
            doc="docs/recording.md",
            cells={"vs_demos": "-" if arm == "demos" else f"{d:+.0f} [{lo:+.0f}, {hi:+.0f}] points"},
        )


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path)
    ap.add_argument("--task", default="pick_place", choices=sorted(BASE_BUDGETS))
    ap.add_argument("--demos", type=int, default=100)
    ap.add_argument("--more", type=int, default=50)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--record", help="write records/ID-round0.json, ID-demos.json and ID-corrections.json")
    ap.add_argument("--smoke", action="store_true")
    a = ap.parse_args(argv)
    if a.smoke:
        with tempfile.TemporaryDirectory() as tmp, in_process():
            # an early takeover: a 3-step policy's states are not what the smoke run is about
            report = run(Path(tmp), "press_button", 1, 1, [0], 1, steps=3, takeover="0.2")
    else:
        if a.out is None:
            ap.error("--out is required (or --smoke)")
        report = run(a.out, a.task, a.demos, a.more, a.seeds, a.episodes, None)
        (a.out / "corrections.json").write_text(json.dumps(report, indent=1))
        if a.record:
            write(a.record, report, argv)
    print("\n".join(lines(report)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
