"""Learning curve of `xr1 demo`: success on unseen seeds against training wall time, per method and training seed.

Each (method, training seed) runs the demo's own commands (``demo_steps`` of its ``DemoPlan``), on one recording
of the task shared by all runs. By default that is the demo's recipe: stage 3 of a shipped base, XR-1 from
``checkpoints/xr1-sim-base`` and the baseline from ``checkpoints/xr1-sim-base-nouvmc`` (the same policy pretrained
without UVMC), each with its task budget; ``--from-scratch``: stages 1-3 on the task's demonstrations (the baseline
without stage 1). The stage-3 command gets ``--keep-every K``: one uninterrupted run keeps a deployable checkpoint
every K steps, and each is deployed on the demo's unseen seeds (the same seeds for every checkpoint: paired).

The x axis is training wall time up to a kept checkpoint: the training commands before stage 3, then stage 3
from its launch to that checkpoint's save (start-up, data loading and a frozen stem's one pass included). The
runs go one at a time, each with the demo's threads (every core): side by side their wall times mean nothing.
The shipped bases' own stages 1-2 are paid once for every task and are not on the axis.

Usage: `.venv/bin/python benchmarks/learning_curve.py --out /tmp/curve [--methods both none] [--seeds 0 1 2]
[--keep-every 200] [--task T --robot R --steps N] [--train-stem] [--from-scratch] [--episodes-from DIR]` (press_button: ~6.5 min a
run on the 2-core machine); `--smoke`: the tiny from-scratch plan, a few steps, a temporary folder (the suite's
check that this script still runs). Writes OUT/curve.json (every evaluation, per-episode outcomes) and
OUT/curve.png; prints a table. Rerun with the same --out to continue: finished runs and evaluations are kept.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._xr1 import in_process  # noqa: E402
from benchmarks._xr1 import xr1 as run_xr1  # noqa: E402
from xr1cli.cli.demo import BASE_MODELS, DemoPlan, demo_steps  # noqa: E402
from xr1cli.deploy.results import wilson_interval  # noqa: E402
from xr1cli.train.checkpoint import KEPT_DIR  # noqa: E402

LABELS = {"both": "XR-1", "none": "baseline (--uvmc none)"}


def xr1(argv: tuple[str, ...] | list[str]) -> float:
    """Run one xr1 command (in its own process, unless --smoke), output hidden; its wall seconds."""
    start = time.perf_counter()
    run_xr1(*argv)
    return time.perf_counter() - start


def plan_for(a: argparse.Namespace, method: str, seed: int) -> DemoPlan:
    task = a.task or DemoPlan.task
    if a.smoke:
        plan = DemoPlan.quick()
    elif a.from_scratch:
        plan = replace(DemoPlan(), task=task)
    else:
        plan = DemoPlan.from_base(BASE_MODELS[method], task)
    changes = {"robot": a.robot, "finetune_steps": a.steps, "freeze_stem": False if a.train_stem else None}
    return replace(plan, uvmc=method, train_seed=seed, **{k: v for k, v in changes.items() if v is not None})


def record(plan: DemoPlan, out: Path) -> Path:
    """The task's demonstrations, recorded once (the demo's record step) into OUT/episodes."""
    step = demo_steps(plan, out)[0]
    if not step.done():
        xr1(step.argv)
        step.after()
    return out / "episodes"


def train(plan: DemoPlan, data: Path, run: Path, keep_every: int) -> Path:
    """The plan's training commands, stage 3 keeping every ``keep_every``-th step; the stage-3 run folder.
    RUN/timing.json: the wall seconds before stage 3, and when stage 3 was launched (epoch seconds)."""
    fine = run / "finetune"
    if (run / "timing.json").is_file():
        return fine
    run.mkdir(parents=True, exist_ok=True)
    if not (run / "episodes").exists():
        (run / "episodes").symlink_to(data.resolve(), target_is_directory=True)
    *earlier, stage3 = [s for s in demo_steps(plan, run) if s.resumable is not None]
    if stage3.resumable != fine:
        raise SystemExit(f"the demo's last training step writes {stage3.resumable}, not {fine}")
    before = sum(xr1([*s.argv, "--no-progress"]) for s in earlier)
    launch = time.time()
    xr1([*stage3.argv, "--no-progress", "--keep-every", str(keep_every)])
    (run / "timing.json").write_text(json.dumps({"before_s": before, "stage3_launch": launch}))
    return fine


def evaluate(plan: DemoPlan, ckpt: Path) -> list[bool]:
    """The demo's deploy step on one kept checkpoint; per-episode success."""
    out = ckpt / "deploy"
    if not (out / "results.json").exists():
        argv = list(demo_steps(plan, ckpt.parent)[-1].argv)
        for flag, value in (("--checkpoint", ckpt), ("--out", out)):
            argv[argv.index(flag) + 1] = str(value)
        xr1(argv)
    return [bool(e["success"]) for e in json.loads((out / "results.json").read_text())["episodes"]]


def curve_rows(a: argparse.Namespace, data: Path, out: Path, method: str, seed: int) -> list[dict]:
    plan = plan_for(a, method, seed)
    run = out / f"{method}-seed{seed}"
    fine = train(plan, data, run, a.keep_every)
    timing = json.loads((run / "timing.json").read_text())
    rows = []
    for ckpt in sorted((fine / KEPT_DIR).iterdir()):
        saved = (ckpt / "model.safetensors").stat().st_mtime  # export keeps the save's mtime
        outcomes = evaluate(plan, ckpt)
        rows.append(
            {"method": method, "seed": seed, "step": int(ckpt.name),
             "wall_minutes": (timing["before_s"] + saved - timing["stage3_launch"]) / 60,
             "successes": sum(outcomes), "episodes": len(outcomes), "outcomes": outcomes}
        )  # fmt: skip
        print(json.dumps({k: v for k, v in rows[-1].items() if k != "outcomes"}), flush=True)
    return rows


def plot(rows: list[dict], path: Path, title: str, xlabel: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=120)
    colours = {"both": "tab:blue", "none": "tab:orange"}
    for method in sorted({r["method"] for r in rows}):
        pts = [r for r in rows if r["method"] == method]
        for seed in sorted({r["seed"] for r in pts}):
            line = sorted((r for r in pts if r["seed"] == seed), key=lambda r: r["step"])
            ax.plot([r["wall_minutes"] for r in line], [100 * r["successes"] / r["episodes"] for r in line],
                    "o-", color=colours.get(method, "grey"), alpha=0.35, lw=1)  # fmt: skip
        steps = sorted({r["step"] for r in pts})
        at = [[r for r in pts if r["step"] == s] for s in steps]
        mean_x = [sum(r["wall_minutes"] for r in group) / len(group) for group in at]
        pooled = [sum(r["successes"] for r in group) / sum(r["episodes"] for r in group) for group in at]
        ax.plot(mean_x, [100 * v for v in pooled], "o-", color=colours.get(method, "grey"), lw=2.5,
                label=f"{LABELS.get(method, method)}: pooled over {len({r['seed'] for r in pts})} seeds")  # fmt: skip
    ax.axhline(80, color="grey", ls=":", lw=1)
    ax.set(xlabel=xlabel, ylabel="success on unseen seeds [%]", ylim=(0, 100), title=title)
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def table(rows: list[dict]) -> str:
    lines = ["| method | seed | stage-3 step | wall min | success | 95 % CI |", "|---|---|---|---|---|---|"]
    for r in rows:
        lo, hi = wilson_interval(r["successes"], r["episodes"])
        lines.append(
            f"| {LABELS.get(r['method'], r['method'])} | {r['seed']} | {r['step']} | {r['wall_minutes']:.1f} | "
            f"{r['successes']}/{r['episodes']} = {100 * r['successes'] / r['episodes']:.0f} % | "
            f"{100 * lo:.0f}-{100 * hi:.0f} % |"
        )
    return "\n".join(lines)


def run(a: argparse.Namespace, out: Path) -> int:
    out.mkdir(parents=True, exist_ok=True)
    first = plan_for(a, a.methods[0], a.seeds[0])
    data = a.episodes_from or record(first, out)
    rows = [r for s in a.seeds for m in a.methods for r in curve_rows(a, data, out, m, s)]
    (out / "curve.json").write_text(json.dumps({"keep_every": a.keep_every, "rows": rows}, indent=1))
    scratch = a.from_scratch or a.smoke
    recipe = "from scratch" if scratch else "stage 3 of the shipped bases"
    title = f"{first.task} on {first.robot}, {first.episodes} demos, {recipe}, {time.strftime('%Y-%m-%d')}"
    axis = "stages 1-3" if scratch else "stage 3"
    plot(rows, out / "curve.png", title, f"training wall time, {axis}, {os.cpu_count()} cores [min]")
    print(table(rows))
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=Path("/tmp/curve"))
    p.add_argument("--methods", nargs="+", default=["both", "none"], choices=["both", "none"])
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--keep-every", type=int, default=200, help="stage-3 steps between evaluated checkpoints")
    p.add_argument("--task", help="the demo's task unless given")
    p.add_argument("--robot", help="the demo's robot unless given")
    p.add_argument("--steps", type=int, help="stage-3 budget (the task's unless given)")
    p.add_argument("--train-stem", action="store_true", help="train the image stem where the task's budget freezes it")
    p.add_argument("--from-scratch", action="store_true", help="stages 1-3 on the task, not stage 3 of the bases")
    p.add_argument("--episodes-from", type=Path, help="reuse this recording of the task instead of recording")
    p.add_argument("--smoke", action="store_true", help="tiny models, a few steps, a temporary folder")
    a = p.parse_args(argv)
    if not a.smoke:
        return run(a, a.out)
    a.methods, a.seeds, a.keep_every = a.methods[-1:], a.seeds[:1], 10  # the baseline: no stage 1, the quickest
    with tempfile.TemporaryDirectory(prefix="xr1-smoke-curve-") as tmp, in_process():
        return run(a, Path(tmp))


if __name__ == "__main__":
    sys.exit(main())
