"""A policy's success under each simulation perturbation (paper Table 3) beside its clean success, paired.

Every condition deploys the same checkpoints on the same evaluation episodes (the reporting block, 200000..,
by default): ``clean`` and each ``--perturb`` name alone (docs/tasks.md, "Perturbations"). Give one
``--checkpoint`` per training seed of a recipe; the difference to ``clean`` is paired over checkpoints and
episodes (bootstrap).

Usage: `.venv/bin/python benchmarks/robustness.py --out DIR --task T --checkpoint CKPT [--checkpoint CKPT2 ...]
[--robot R] [--episodes 50] [--seed 200000] [--perturb lighting table background distractors objects]
[--engine eager|onnx] [--record ID]`. Every deploy is a folder (DIR/<condition>-<i>): rerun with the same --out
to continue. `--record ID` writes records/ID-<condition>.json. `--smoke`: the shipped base on press_button, one
episode, clean and `lighting`, in a temporary folder.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._xr1 import deploy_outcomes, in_process, xr1  # noqa: E402
from xr1cli.benchsuite import paired_difference  # noqa: E402
from xr1cli.deploy.evaluate import REPORTING_EVAL_SEED  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PERTURBATIONS = ("lighting", "table", "background", "distractors", "objects")


def deploy(
    out: Path, ckpt: Path, task: str, robot: str | None, episodes: int, seed: int, perturb: str, engine: str
) -> list[float]:
    """Per-episode success (ordered by seed) of one checkpoint under one condition; deploys unless done."""
    if not (out / "results.json").exists():
        extra = ["--robot", robot] if robot else []
        extra += ["--perturb", perturb] if perturb != "clean" else []
        xr1("deploy", "--checkpoint", ckpt, "--task", task, "--episodes", episodes, "--seed", seed, "--videos", 0,
            "--engine", engine, "--out", out, "--overwrite", *extra)  # fmt: skip
    return deploy_outcomes(out)


def run(out: Path, task: str, ckpts: list[Path], robot: str | None, episodes: int, seed: int,
        perturbs: list[str], engine: str = "eager") -> dict:  # fmt: skip
    conditions = ["clean", *perturbs]
    outcomes = {
        c: [deploy(out / f"{c}-{i}", ck, task, robot, episodes, seed, c, engine) for i, ck in enumerate(ckpts)]
        for c in conditions
    }
    clean = np.array(outcomes["clean"])
    diffs = {c: paired_difference(np.array(outcomes[c]) * 100, clean * 100) for c in perturbs}
    return {"task": task, "robot": robot, "checkpoints": [str(c) for c in ckpts], "episodes": episodes,
            "seed": seed, "engine": engine, "outcomes": outcomes, "vs_clean": diffs}  # fmt: skip


def lines(r: dict) -> list[str]:
    out = [f"{r['task']}: {len(r['checkpoints'])} checkpoint(s) x {r['episodes']} episodes from seed {r['seed']}"]
    for cond, rows in r["outcomes"].items():
        per = ", ".join(f"{int(sum(x))}/{len(x)}" for x in rows)
        diff = r["vs_clean"].get(cond)
        tail = "" if diff is None else f"  vs clean {diff[0]:+.1f} points [{diff[1]:+.1f}, {diff[2]:+.1f}]"
        out.append(f"  {cond:12s} {per}{tail}")
    return out


def write(record_id: str, r: dict, argv: list[str]) -> None:
    from xr1cli.records import success_result, write_record

    for cond, rows in r["outcomes"].items():
        succ, counts = [int(sum(x)) for x in rows], [len(x) for x in rows]
        diff = r["vs_clean"].get(cond)
        vs = "-" if diff is None else f"{diff[0]:+.0f} [{diff[1]:+.0f}, {diff[2]:+.0f}] points"
        write_record(
            f"{record_id}-{cond}",
            title=f"{r['task']} under `{cond}`" if cond != "clean" else f"{r['task']}, no perturbation",
            command="benchmarks/robustness.py " + " ".join(argv),
            eval_seeds=f"{r['seed']}-{r['seed'] + r['episodes'] - 1}",
            counts=counts,
            successes=succ,
            result=success_result(succ, counts),
            notes=f"Checkpoints: {', '.join(r['checkpoints'])}; engine {r['engine']}; the same episodes in every "
            "condition; the difference to clean is a paired bootstrap over checkpoints and episodes.",
            label=f"`{cond}`" if cond != "clean" else "clean",
            doc="docs/demo.md",
            cells={"vs_clean": vs},
        )


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path)
    ap.add_argument("--task")
    ap.add_argument("--checkpoint", type=Path, action="append", default=[])
    ap.add_argument("--robot")
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--seed", type=int, default=REPORTING_EVAL_SEED)
    ap.add_argument("--perturb", nargs="+", default=list(PERTURBATIONS), choices=PERTURBATIONS)
    ap.add_argument("--engine", default="eager", choices=("eager", "onnx"), help="as xr1 deploy --engine")
    ap.add_argument("--record", help="write records/ID-<condition>.json")
    ap.add_argument("--smoke", action="store_true")
    a = ap.parse_args(argv)
    if a.smoke:
        with tempfile.TemporaryDirectory() as tmp, in_process():
            report = run(Path(tmp), "press_button", [ROOT / "checkpoints" / "xr1-sim-base"], "ur5e", 1, a.seed,
                         ["lighting"])  # fmt: skip
    else:
        if a.out is None or a.task is None or not a.checkpoint:
            ap.error("--out, --task and at least one --checkpoint are required (or --smoke)")
        a.out.mkdir(parents=True, exist_ok=True)
        report = run(a.out, a.task, a.checkpoint, a.robot, a.episodes, a.seed, a.perturb, a.engine)
        (a.out / "robustness.json").write_text(json.dumps(report, indent=1))
        if a.record:
            write(a.record, report, argv)
    print("\n".join(lines(report)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
