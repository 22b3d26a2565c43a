"""The paper's nearest-neighbour statistic (Table 12) on simulation data: record, train stage 1, analyse.

    .venv/bin/python benchmarks/stage1_phases.py                      # 4 ur5e tasks x 40 episodes, cpu preset
    .venv/bin/python benchmarks/stage1_phases.py --minutes 15 --steps 1100 --out /tmp/ph
    .venv/bin/python benchmarks/stage1_phases.py --reseed --run codes_reseed   # with --reseed-dead-codes
    .venv/bin/python benchmarks/stage1_phases.py --analyse-only       # re-analyse an existing run
    .venv/bin/python benchmarks/stage1_phases.py --smoke              # 2 press_button episodes, tiny, 2 steps

1. `xr1 record --robot ur5e --task T --teleop scripted --episodes N --out OUT/T` for each task (skipped where OUT/T
   holds N episodes already): every frame carries the expert segment as its phase (`/phase`).
2. `xr1 learn-codes` on all tasks together with the `cpu` preset, `OMP_NUM_THREADS=1`, for `--steps` steps or at most
   `--minutes` of wall time (then stopped; its last checkpoint, saved every `--save-every` steps, is analysed).
3. `xr1 codes analyse` on every task folder: per task and overall, the fraction of windows whose nearest
   other-episode motion code (MC->MC), vision code for the motion code (MC->VC) or vision code (VC->VC) has the
   same task and phase, against chance; Table 12's SE.ST./SE.DT. similarities; code usage. Writes OUT/RUN/nn.json.

``--smoke``: the same three steps on 2 press_button episodes at 32 px, the tiny preset for 2 steps, in a temporary
folder (removed; ``--out`` to keep it): the test suite's check that the script still runs (numbers meaningless).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

XR1 = [sys.executable, "-m", "xr1cli.cli.main"]
TASKS = ("pick_place", "press_button", "open_drawer", "stack")


def run(cmd: list[str], env: dict[str, str], timeout: float | None = None) -> tuple[int, float]:
    """(exit code, wall [s]); code -1 where the command was stopped at ``timeout``."""
    print("$", " ".join(cmd), flush=True)
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, env=env)
    try:
        code = proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        code = -1
    return code, time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, help="work folder (default: /tmp/ph; --smoke: a temporary one)")
    ap.add_argument("--tasks", default=",".join(TASKS))
    ap.add_argument("--episodes", type=int, default=40)
    ap.add_argument("--steps", type=int, default=1100, help="scheduled training steps (cosine decay over these)")
    ap.add_argument("--minutes", type=float, default=15.0, help="training wall-clock cap [min]")
    ap.add_argument("--save-every", type=int, default=50)
    ap.add_argument("--reseed", action="store_true", help="train with --reseed-dead-codes")
    ap.add_argument("--run", default=None, help="checkpoint folder name under --out (default codes[_reseed])")
    ap.add_argument("--analyse-only", action="store_true")
    ap.add_argument("--smoke", action="store_true", help="2 episodes, tiny preset, 2 steps: does it still run")
    args = ap.parse_args()
    if not args.smoke:
        return phases(args, args.out or Path("/tmp/ph"), preset="cpu", record_extra=[])
    args.tasks, args.episodes, args.steps, args.save_every = "press_button", 2, 2, 1
    with tempfile.TemporaryDirectory(prefix="xr1-smoke-stage1-phases-") as tmp:
        return phases(args, args.out or Path(tmp), preset="tiny", record_extra=["--camera-size", "32"])


def phases(args: argparse.Namespace, out: Path, preset: str, record_extra: list[str]) -> int:
    """Record, train and analyse under ``out`` (steps 1-3 of the module docstring); 0 on success."""
    args.out = out
    tasks = [t for t in args.tasks.split(",") if t]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    ck = args.out / (args.run or ("codes_reseed" if args.reseed else "codes"))
    data = [args.out / t for t in tasks]

    if not args.analyse_only:
        for task, folder in zip(tasks, data, strict=True):
            if len(list(folder.glob("*.mcap"))) >= args.episodes:
                print(f"{folder}: {args.episodes} episodes recorded already")
                continue
            cmd = [*XR1, "record", "--robot", "ur5e", "--task", task, "--teleop", "scripted"]
            code, wall = run([*cmd, "--episodes", str(args.episodes), "--out", str(folder), *record_extra], env)
            print(f"recorded {task} in {wall:.0f} s (exit {code})")
        cmd = [*XR1, "learn-codes", *(a for d in data for a in ("--data", str(d))), "--preset", preset]
        cmd += ["--steps", str(args.steps), "--save-every", str(args.save_every), "--log-every", "20"]
        cmd += ["--out", str(ck), "--no-progress"] + (["--reseed-dead-codes"] if args.reseed else [])
        code, wall = run(cmd, env, timeout=args.minutes * 60)
        print(f"trained {wall / 60:.1f} min (exit {code}{', stopped at the cap' if code == -1 else ''})")

    metrics = [json.loads(line) for line in (ck / "metrics.jsonl").read_text().splitlines() if line.strip()]
    state = json.loads((ck / "training_state" / "state.json").read_text()) if (ck / "training_state").exists() else {}
    last = metrics[-1] if metrics else {}
    print(f"checkpoint {ck}: saved step {state.get('step', '?')}, last logged step {last.get('step', '?')}")
    keys = ("loss", "motion_flow", "vision_recon", "align", "motion_perplexity", "vision_perplexity")
    print("  last metrics: " + ", ".join(f"{k} {last[k]:.3g}" for k in keys if k in last))
    report = ck / "nn.json"
    cmd = [*XR1, "codes", "analyse", "--checkpoint", str(ck), *(a for d in data for a in ("--data", str(d)))]
    code, wall = run([*cmd, "--out", str(report)], {**env, "COLUMNS": "110"})
    if code != 0:
        return 1
    rep = json.loads(report.read_text())
    print(
        f"analysed in {wall:.0f} s; hit rate / chance (same task & phase: MC->MC, MC->VC, VC->VC; same task: MC->MC):"
    )
    rows = [*rep["retrieval"]["per_task"].items(), ("overall", rep["retrieval"]["overall"])]
    for name, r in rows:
        ratios = [
            f"{r[k] / r['chance']:.1f}x" if r[k] is not None else "-"
            for k in ("motion_same_label", "vision_matches_motion", "vision_same_label")
        ]
        task_ratio = f"{r['motion_same_task'] / r['task_chance']:.1f}x" if r["motion_same_task"] is not None else "-"
        print(f"  {name:13s} {' '.join(ratios)}  task {task_ratio}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
