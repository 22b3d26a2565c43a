"""The demo's stage-3 training throughput of code trees side by side, on the same episodes, interleaved.

Each tree runs stage 3 exactly as its own ``xr1 demo`` does: the command comes from that tree's ``demo_steps`` and
the torch threads from its ``share_cores`` (at d2c9ca4, 2026-12-12, the baseline of docs/policy.md "Training speed": ``finetune --from`` a
stage-2 run, one thread; now ``finetune --fresh-expert --from`` the shipped base, ``--freeze-stem`` where the
task's budget says so, every core). The stages before it run at a few steps each: they only make the checkpoint
stage 3 starts from. Each round runs every tree once, in turn, so a change of load on this shared machine hits
both alike; the ratios are the figures.

Reported per tree: steady samples/s (the median of the logged periods after the first), the fixed cost of the
command (start-up, data loading and, with ``--freeze-stem``, the one pass that encodes every frame), and the
wall time of 1,000 stage-3 steps that follows from the two.

Usage: `.venv/bin/python benchmarks/train_throughput.py --data EPISODES --trees OLD_CHECKOUT . [--steps 100]
[--task pick_place]` (EPISODES: the demo's recording of the task, e.g. demo_out/episodes; an older commit:
`git worktree add /tmp/old d2c9ca4`).
`--smoke`: this tree, 3 steps, on two generated episodes.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

# Run inside a tree (PYTHONPATH=tree): its demo's plan at STEPS stage-3 steps, earlier training stages at 10 steps.
WORKER = r"""
import dataclasses, json, sys, time
from pathlib import Path
from xr1cli.cli import demo
from xr1cli.cli.main import main
from xr1cli.pipeline import share_cores
import torch

out, data, steps, task = Path(sys.argv[1]), Path(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
share_cores()
if hasattr(demo.DemoPlan, "from_base"):
    plan = demo.DemoPlan.from_base(demo.BASE_MODELS["both"], task)
else:  # before the shipped base (d2c9ca4): stages 1-3 on the task's demonstrations
    plan = dataclasses.replace(demo.DemoPlan(), task=task)
plan = dataclasses.replace(plan, finetune_steps=steps, codes_steps=10, pretrain_steps=10)
out.mkdir(parents=True)
(out / "episodes").symlink_to(data.resolve(), target_is_directory=True)
for step in demo.demo_steps(plan, out):
    quiet = [*step.argv, "--no-progress"]
    if step.name.startswith("stage 3"):
        start = time.perf_counter()
        code = main([*quiet, "--log-every", str(max(1, steps // 5))])
        wall = time.perf_counter() - start
        print(json.dumps({"code": code, "wall_s": wall, "threads": torch.get_num_threads(), "argv": step.argv}))
        break
    if step.name.startswith("stage"):
        assert main(quiet) == 0, step.name
"""


def run_tree(tree: Path, data: Path, steps: int, task: str, work: Path) -> dict:
    out = work / f"run-{len(list(work.iterdir()))}"
    env = {k: v for k, v in os.environ.items() if k != "OMP_NUM_THREADS"}  # the tree's demo picks its threads
    env["PYTHONPATH"] = str(tree.resolve())
    r = subprocess.run(
        [sys.executable, "-c", WORKER, str(out), str(data), str(steps), task],
        env=env,
        cwd=tree,
        capture_output=True,
        text=True,
    )
    if r.returncode != 0:
        raise SystemExit(f"{tree}: the stage-3 run failed:\n{r.stderr[-2000:]}")
    res = json.loads(r.stdout.strip().splitlines()[-1])
    rows = [json.loads(x) for x in next(out.glob("*finetune*/metrics.jsonl")).read_text().splitlines() if x.strip()]
    batch = json.loads(next(out.glob("*finetune*/config.json")).read_text())["train"]["batch_size"]
    steady = statistics.median(r["samples_per_s"] for r in rows[1:] or rows)
    fixed = res["wall_s"] - steps * batch / steady
    return {**res, "steady": steady, "fixed_s": fixed, "s_per_1000": fixed + 1000 * batch / steady}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", type=Path, help="the demo's episode folder (e.g. demo_out/episodes)")
    p.add_argument("--trees", type=Path, nargs="+", default=[Path(".")], help="code trees (checkouts) to compare")
    p.add_argument("--steps", type=int, default=100)
    p.add_argument("--rounds", type=int, default=1)
    p.add_argument("--task", default="press_button", help="the demo's task (its budget picks the stage-3 options)")
    p.add_argument("--smoke", action="store_true", help="this tree, 3 steps, on two generated episodes")
    a = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        if a.smoke:
            sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
            from tests.train.episodes import write_dataset

            a.data, a.steps, a.rounds, a.trees = write_dataset(work / "data", 2), 3, 1, [Path(".")]
        if a.data is None:
            p.error("--data DIR is needed (or --smoke)")
        (work / "runs").mkdir()
        runs: dict[str, list[dict]] = {str(t): [] for t in a.trees}
        for _ in range(a.rounds):
            for tree in a.trees:
                res = run_tree(tree, a.data, a.steps, a.task, work / "runs")
                runs[str(tree)].append(res)
                print(f"{tree}: {res['steady']:.1f} samples/s, {res['threads']} thread(s): {' '.join(res['argv'][:3])}")
    first = statistics.median(r["steady"] for r in runs[str(a.trees[0])])
    first_wall = statistics.median(r["s_per_1000"] for r in runs[str(a.trees[0])])
    print("\n| tree | threads | samples/s | vs first | fixed cost [s] | 1,000 steps [s] | vs first |")
    print("|---|---|---|---|---|---|---|")
    for tree, rs in runs.items():
        s, f, w = (statistics.median(r[k] for r in rs) for k in ("steady", "fixed_s", "s_per_1000"))
        print(
            f"| {tree} | {rs[0]['threads']} | {s:.1f} | {s / first:.2f}x | {f:.0f} | {w:.0f} | {first_wall / w:.2f}x |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
