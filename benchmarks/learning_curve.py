"""Learning curve of the demo's recipe: success on unseen seeds against training CPU time, per method and seed.

Each (method, training seed) runs the demo's budget (`DemoPlan`: 150 scripted press_button demonstrations on ur5e,
recorded once and shared; stage 1 / 2 / 3 = 60 / 100 / 1500 steps of the cpu presets) with the xr1 commands, but
stage 3 runs in segments (`finetune --stop-at K`, then `--resume`: the same run as one uninterrupted command, an
exact resume) and every segment's checkpoint is evaluated on the same unseen seeds (paired).

The x axis is training CPU time (user + system of the xr1 commands, stages 1-3): the demo trains on one thread, so
on a quiet machine this is its wall time, and it does not grow when other jobs share the cores.

Usage: `.venv/bin/python benchmarks/learning_curve.py --out /tmp/curve [--methods both none] [--seeds 0 1 2]
[--at 500 1000 1500] [--jobs 2]` (~20 min of one core per method x seed); `--task T --robot R --steps N` runs the
same recipe on another task with a stage-3 budget of N steps, `--episodes-from DIR` reuses a finished recording;
`--smoke`: tiny models, a few steps, a temporary folder (the suite's check that this script still runs).
Writes OUT/curve.json (every evaluation, per-episode outcomes) and OUT/curve.png; prints a table.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

from xr1cli.cli.demo import DemoPlan
from xr1cli.deploy.results import wilson_interval
from xr1cli.train.checkpoint import export_weights

LABELS = {"both": "XR-1", "none": "baseline (--uvmc none)"}


@dataclass(frozen=True)
class Curve:
    plan: DemoPlan
    at: tuple[int, ...]  # stage-3 steps where a checkpoint is evaluated (the last is plan.finetune_steps)
    curve_episodes: int  # evaluation episodes at the intermediate checkpoints (the last uses plan.eval_episodes)


def xr1(*args: str) -> float:
    """Run one xr1 command; its CPU seconds (user + system of that child alone: runs may go side by side)."""
    env = {**os.environ, "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, "-m", "xr1cli.cli.main", *args]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise subprocess.CalledProcessError(proc.returncode, cmd)
    return usage.ru_utime + usage.ru_stime


def record(plan: DemoPlan, out: Path) -> Path:
    data = out / "episodes"
    if not (data / ".complete").exists():
        shutil.rmtree(data, ignore_errors=True)
        xr1("record", "--robot", plan.robot, "--task", plan.task, "--teleop", "scripted",
            "--episodes", str(plan.episodes), "--seed", "0", "--out", str(data))  # fmt: skip
        (data / ".complete").write_text("")
    return data


def evaluate(curve: Curve, ckpt: Path, episodes: int) -> list[bool]:
    p = curve.plan
    out = ckpt / "deploy"
    if not (out / "results.json").exists():
        xr1("deploy", "--overwrite", "--backend", "sim", "--checkpoint", str(ckpt), "--task", p.task,
            "--robot", p.robot, "--episodes", str(episodes), "--seed", str(p.eval_seed), "--out", str(out),
            "--chunking", p.chunking)  # fmt: skip
    return [bool(e["success"]) for e in json.loads((out / "results.json").read_text())["episodes"]]


def train_and_evaluate(curve: Curve, data: Path, out: Path, method: str, seed: int) -> list[dict]:
    """One (method, seed): stages 1-2, then stage 3 in segments with an evaluation after each."""
    p, run = curve.plan, out / f"{method}-seed{seed}"
    run.mkdir(parents=True, exist_ok=True)
    common = ["--data", str(data), "--seed", str(seed), "--no-progress"]
    cpu = 0.0
    codes = []
    if method != "none":
        cpu += xr1("learn-codes", *common, "--out", str(run / "codes"), "--preset", p.preset_codes,
                   "--steps", str(p.codes_steps))  # fmt: skip
        codes = ["--codes", str(run / "codes")]
    cpu += xr1("pretrain", *common, "--out", str(run / "pretrain"), "--preset", p.preset_policy,
               "--steps", str(p.pretrain_steps), "--uvmc", method, *codes)  # fmt: skip
    rows, fine = [], run / "finetune"
    for i, step in enumerate(curve.at):
        if i == 0:
            cpu += xr1("finetune", *common, "--from", str(run / "pretrain"), "--out", str(fine),
                       "--steps", str(p.finetune_steps), "--stop-at", str(step))  # fmt: skip
        else:
            cpu += xr1("finetune", "--out", str(fine), "--resume", "--stop-at", str(step), "--no-progress")
        episodes = p.eval_episodes if step == curve.at[-1] else curve.curve_episodes
        outcomes = evaluate(curve, export_weights(fine, run / f"step{step}"), episodes)
        rows.append(
            {"method": method, "seed": seed, "step": step, "cpu_minutes": cpu / 60,
             "successes": sum(outcomes), "episodes": len(outcomes), "outcomes": outcomes}
        )  # fmt: skip
        print(json.dumps({k: v for k, v in rows[-1].items() if k != "outcomes"}), flush=True)
    return rows


def plot(rows: list[dict], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=120)
    colours = {"both": "tab:blue", "none": "tab:orange"}
    for method in sorted({r["method"] for r in rows}):
        pts = [r for r in rows if r["method"] == method]
        for seed in sorted({r["seed"] for r in pts}):
            line = sorted((r for r in pts if r["seed"] == seed), key=lambda r: r["step"])
            ax.plot([r["cpu_minutes"] for r in line], [100 * r["successes"] / r["episodes"] for r in line],
                    "o-", color=colours.get(method, "grey"), alpha=0.35, lw=1)  # fmt: skip
        steps = sorted({r["step"] for r in pts})
        mean_x = [
            sum(r["cpu_minutes"] for r in pts if r["step"] == s) / len([r for r in pts if r["step"] == s])
            for s in steps
        ]
        pooled = [
            sum(r["successes"] for r in pts if r["step"] == s) / sum(r["episodes"] for r in pts if r["step"] == s)
            for s in steps
        ]
        ax.plot(mean_x, [100 * v for v in pooled], "o-", color=colours.get(method, "grey"), lw=2.5,
                label=f"{LABELS.get(method, method)}: pooled over {len({r['seed'] for r in pts})} seeds")  # fmt: skip
    ax.axhline(80, color="grey", ls=":", lw=1)
    ax.set(
        xlabel="training CPU time, stages 1-3 [min] (one thread)",
        ylabel="success on unseen seeds [%]",
        ylim=(0, 100),
        title=title,
    )
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def table(rows: list[dict]) -> str:
    lines = [
        "| method | seed | stage-3 step | CPU min | success | 95 % CI |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        lo, hi = wilson_interval(r["successes"], r["episodes"])
        lines.append(
            f"| {LABELS.get(r['method'], r['method'])} | {r['seed']} | {r['step']} | "
            f"{r['cpu_minutes']:.1f} | {r['successes']}/{r['episodes']} = {100 * r['successes'] / r['episodes']:.0f} % | "
            f"{100 * lo:.0f}-{100 * hi:.0f} % |"
        )
    return "\n".join(lines)


def run(a: argparse.Namespace, out: Path) -> int:
    plan = DemoPlan.quick() if a.smoke else DemoPlan()
    changes = {"task": a.task, "robot": a.robot, "finetune_steps": a.steps}
    plan = replace(plan, **{k: v for k, v in changes.items() if v is not None})
    at = tuple(a.at) if not a.smoke else (10, 20)
    if at[-1] != plan.finetune_steps:
        at = (*[s for s in at if s < plan.finetune_steps], plan.finetune_steps)
    curve = Curve(plan, at, a.curve_episodes if not a.smoke else 1)
    out.mkdir(parents=True, exist_ok=True)
    data = a.episodes_from or record(plan, out)
    jobs = [(m, s) for s in a.seeds for m in a.methods]
    with concurrent.futures.ThreadPoolExecutor(max_workers=a.jobs) as pool:
        futures = [pool.submit(train_and_evaluate, curve, data, out, m, s) for m, s in jobs]
        rows = [r for f in futures for r in f.result()]
    (out / "curve.json").write_text(json.dumps({"at": at, "rows": rows}, indent=1))
    plot(rows, out / "curve.png", f"{plan.task} on {plan.robot}, {plan.episodes} demos, {time.strftime('%Y-%m-%d')}")
    print(table(rows))
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=Path("/tmp/curve"))
    p.add_argument("--methods", nargs="+", default=["both", "none"], choices=["both", "none"])
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--at", type=int, nargs="+", default=[500, 1000, 1500], help="stage-3 steps to evaluate")
    p.add_argument("--task", help="the demo's task unless given")
    p.add_argument("--robot", help="the demo's robot unless given")
    p.add_argument("--steps", type=int, help="stage-3 budget (the demo's unless given; the last checkpoint evaluated)")
    p.add_argument("--episodes-from", type=Path, help="reuse this recording of the task instead of recording")
    p.add_argument("--curve-episodes", type=int, default=25, help="evaluation episodes before the last checkpoint")
    p.add_argument("--jobs", type=int, default=1, help="(method, seed) runs side by side (one thread each)")
    p.add_argument("--smoke", action="store_true", help="tiny models, a few steps, a temporary folder")
    a = p.parse_args(argv)
    if not a.smoke:
        return run(a, a.out)
    a.methods, a.seeds = a.methods[-1:], a.seeds[:1]  # the baseline: no stage 1, the quickest
    with tempfile.TemporaryDirectory(prefix="xr1-smoke-curve-") as tmp:
        return run(a, Path(tmp))


if __name__ == "__main__":
    sys.exit(main())
