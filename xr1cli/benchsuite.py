"""`xr1 bench`: the paper's comparison (Tables 1, 2 and 5) reproduced in simulation, end to end, equal budgets.

For a suite of (robot, task) pairs: scripted demonstrations per pair, then per training seed: stage 1 on all of
them; per method a stage-2 run on the whole mixture, a stage-3 run and a closed-loop evaluation on unseen seeds per
pair. Every method gets the same data, steps, training seeds and evaluation seeds, so methods are compared
*paired*: the difference to the baseline is bootstrapped over training seeds and evaluation episodes together.

Methods: XR-1 (UVMC both) and the baseline without latent tokens (`--uvmc none`, a pi0-style policy); with
ablations also motion-only, vision-only, XR-1 on codes learned without the alignment loss, and "DT" (Table 5: from
the stage-1 checkpoint straight to the task data with L_uvmc + L_act, given stage 2's steps in its one stage).
"""

from __future__ import annotations

import concurrent.futures
import json
import multiprocessing
import os
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from xr1cli.errors import XR1Error
from xr1cli.pipeline import Step, cli, record_step, run_steps, training_done

BASELINE = "baseline (no UVMC)"
DT = "XR-1 DT"
METHODS = {  # name -> (policy --uvmc, stage-1 run or None, has a stage 2)
    "XR-1": ("both", "codes", True),
    BASELINE: ("none", None, True),
    # the baseline with XR-1's one other advantage, its action expert initialised from the stage-1 motion decoder,
    # and no L_uvmc: XR-1 minus this row is what the UVMC loss itself adds (on the standard bench this row beat XR-1: docs/bench.md)
    "baseline + stage-1 expert": ("none", "codes", True),
}
ABLATIONS = {
    "XR-1 motion-only": ("motion-only", "codes", True),
    "XR-1 vision-only": ("vision-only", "codes", True),
    "XR-1 w/o alignment": ("both", "codes-noalign", True),
    DT: ("both", "codes", False),
}


@dataclass(frozen=True)
class BenchPlan:
    pairs: tuple[tuple[str, str], ...]  # (robot, task)
    episodes: int  # demonstrations per pair
    codes_steps: int
    pretrain_steps: int
    finetune_steps: int
    eval_episodes: int  # per pair and training seed
    eval_seed: int = 100_000
    preset: str = "cpu"
    ablations: bool = False
    train_seeds: tuple[int, ...] = (0,)

    def all_methods(self) -> dict[str, tuple[str, str | None, bool]]:
        return {**METHODS, **(ABLATIONS if self.ablations else {})}


# The smoke run: sized from the demo's measurements to fit 30 minutes on 2 cores (measured 27.0 min wall, 22 CPU-min,
# 2026-12-12, the 2-core development VM with other jobs beside it; docs/bench.md). One training seed, 20 eval seeds:
# +-20-point intervals, it cannot resolve a 15-point gap.
QUICK = BenchPlan(
    pairs=(("ur5e", "press_button"), ("ur5e_dual", "press_button")),
    episodes=100, codes_steps=60, pretrain_steps=200, finetune_steps=600, eval_episodes=20,
)  # fmt: skip
# Sized to resolve a 15-point gap: 2 training seeds x 50 paired eval seeds = 100 episodes per method, all six rows.
# open_drawer, not press_button: on press_button the demo's recipe already gives XR-1 100 % and the baseline 96 %
# (README), so no gap could show. 300 stage-1 steps: the codes are quantized from step 30 and do not collapse
# (docs/stage1.md). Run with --jobs 2 here: the two training seeds side by side (docs/bench.md has its time).
STANDARD = BenchPlan(
    pairs=(("ur5e", "open_drawer"),),
    episodes=150, codes_steps=300, pretrain_steps=100, finetune_steps=1000, eval_episodes=50,
    ablations=True, train_seeds=(0, 1),
)  # fmt: skip
# Not run here: ~9 h per training seed on the 2-core VM at the quick run's per-step rates (docs/bench.md).
FULL = BenchPlan(
    pairs=tuple(
        (r, t)
        for r in ("ur5e", "ur5e_dual", "franka_dual")
        for t in ("pick_place", "stack", "press_button", "open_drawer")
    )
    + (("ur5e_dual", "handover"), ("franka_dual", "handover")),
    episodes=100,
    codes_steps=4000,
    pretrain_steps=6000,
    finetune_steps=2000,
    eval_episodes=50,
    train_seeds=(0, 1),
)


def slug(text: str) -> str:
    return re.sub(r"-+", "-", "".join(c if c.isalnum() else "-" for c in text.lower())).strip("-")


def method_root(out: Path, method: str, seed: int) -> Path:
    return out / slug(method) / f"seed-{seed}"


def _data(plan: BenchPlan, out: Path) -> dict[tuple[str, str], Path]:
    return {p: out / "data" / f"{p[0]}-{p[1]}" for p in plan.pairs}


def record_steps(plan: BenchPlan, out: Path) -> list[Step]:
    """The scripted demonstrations of every pair: recorded once, shared by every method and training seed."""
    return [
        record_step(
            f"record {robot}/{task}",
            cli("record", robot=robot, task=task, teleop="scripted", episodes=plan.episodes, seed=0, out=folder),
            folder,
        )
        for (robot, task), folder in _data(plan, out).items()
    ]


def seed_steps(plan: BenchPlan, out: Path, seed: int) -> list[Step]:
    """Everything one training seed trains and evaluates: independent of the other seeds' steps (own folders)."""
    data, quiet = _data(plan, out), "--no-progress"
    folders, steps = list(data.values()), []
    for codes in sorted({c for _, c, _ in plan.all_methods().values() if c}):
        run = out / f"{codes}-seed-{seed}"
        flags = (quiet, "--no-align") if codes == "codes-noalign" else (quiet,)
        learn = cli("learn-codes", *flags, data=folders, out=run, preset=plan.preset, steps=plan.codes_steps, seed=seed)
        steps.append(Step(f"stage 1 ({codes}, seed {seed})", learn, done=lambda r=run: training_done(r), resumable=run))
    for method, spec in plan.all_methods().items():
        steps += _method_steps(plan, out, data, method, spec, seed)
    return steps


def bench_steps(plan: BenchPlan, out: Path) -> list[Step]:
    """The whole suite in one order: the recordings, then each training seed's steps."""
    return record_steps(plan, out) + [step for seed in plan.train_seeds for step in seed_steps(plan, out, seed)]


def _method_steps(plan: BenchPlan, out: Path, data: dict, method: str, spec: tuple, seed: int) -> list[Step]:
    uvmc, codes, stage2 = spec
    root, quiet = method_root(out, method, seed), "--no-progress"
    codes_run = out / f"{codes}-seed-{seed}" if codes else None
    steps: list[Step] = []
    pre = root / "pretrain"
    if stage2:
        codes_opt = {"codes": codes_run} if codes_run else {}
        pretrain = cli(
            "pretrain", quiet, data=list(data.values()), out=pre, preset=plan.preset, uvmc=uvmc,
            steps=plan.pretrain_steps, seed=seed, **codes_opt,
        )  # fmt: skip
        steps.append(
            Step(f"{method} seed {seed}: stage 2", pretrain, done=lambda r=pre: training_done(r), resumable=pre)
        )
    for (robot, task), folder in data.items():
        fine, dep = root / f"finetune-{robot}-{task}", root / f"deploy-{robot}-{task}"
        if stage2:
            finetune = cli(
                "finetune", quiet, data=folder, out=fine, steps=plan.finetune_steps, seed=seed, **{"from": pre}
            )
        else:  # DT: stage 1 -> the task data with L_uvmc + L_act, given stage 2's steps as well
            finetune = cli(
                "finetune", quiet, data=folder, out=fine, preset=plan.preset, uvmc=uvmc, seed=seed,
                steps=plan.pretrain_steps + plan.finetune_steps, **{"from": codes_run},
            )  # fmt: skip
        deploy = cli(
            "deploy", checkpoint=fine, task=task, robot=robot, episodes=plan.eval_episodes, seed=plan.eval_seed,
            out=dep, videos=1,
        )  # fmt: skip
        name = f"{method} seed {seed}"
        steps.append(
            Step(f"{name}: stage 3 {robot}/{task}", finetune, done=lambda r=fine: training_done(r), resumable=fine)
        )
        steps.append(Step(f"{name}: deploy {robot}/{task}", deploy, done=lambda d=dep: _evaluated(d, plan)))
    return steps


def _evaluated(folder: Path, plan: BenchPlan) -> bool:
    path = folder / "results.json"
    return path.is_file() and json.loads(path.read_text())["aggregate"]["episodes"] == plan.eval_episodes


def successes(plan: BenchPlan, out: Path, method: str) -> np.ndarray:
    """(training seeds, pairs x eval seeds) 0/1: every evaluation episode of a method, in one fixed order."""
    rows = []
    for seed in plan.train_seeds:
        row: list[float] = []
        for robot, task in plan.pairs:
            res = json.loads((method_root(out, method, seed) / f"deploy-{robot}-{task}" / "results.json").read_text())
            by_seed = {e["seed"]: float(e["success"]) for e in res["episodes"]}
            row += [by_seed[plan.eval_seed + i] for i in range(plan.eval_episodes)]
        rows.append(row)
    return np.array(rows)


def paired_difference(a: np.ndarray, b: np.ndarray, draws: int = 10_000, seed: int = 0) -> tuple[float, float, float]:
    """Mean of a - b and its 95 % percentile interval, bootstrapping training seeds and evaluation episodes.

    ``a``, ``b``: (seeds, episodes) outcomes of two methods trained with the same seeds and evaluated on the same
    episodes; each draw resamples seeds and episodes with replacement, the same ones for both (paired)."""
    rng = np.random.default_rng(seed)
    s, e = a.shape
    diff = a - b
    rows = rng.integers(0, s, (draws, s))
    cols = rng.integers(0, e, (draws, e))
    means = diff[rows[:, :, None], cols[:, None, :]].mean(axis=(1, 2))
    lo, hi = np.percentile(means, [2.5, 97.5])
    return float(diff.mean()), float(lo), float(hi)


def collect(plan: BenchPlan, out: Path) -> dict:
    """The results as JSON: success % per method and pair (over all training seeds), the average, per-seed
    averages, and the paired difference to the baseline with its 95 % interval."""
    from xr1cli.deploy.results import wilson_interval

    base = successes(plan, out, BASELINE)
    rows = {}
    for method in plan.all_methods():
        outcomes = successes(plan, out, method)
        cells = {}
        for i, (robot, task) in enumerate(plan.pairs):
            part = outcomes[:, i * plan.eval_episodes : (i + 1) * plan.eval_episodes]
            reach = [_reach(out, method, seed, robot, task) for seed in plan.train_seeds]
            k, n = int(part.sum()), part.size
            cells[f"{robot}/{task}"] = {
                "success_rate": k / n,
                "ci95": list(wilson_interval(k, n)),
                "episodes": n,
                "median_reach_mm": float(np.median([r for r in reach if r is not None]))
                if any(r is not None for r in reach)
                else None,
            }
        row = {
            "pairs": cells,
            "average": float(outcomes.mean()),
            "per_seed": {str(s): float(outcomes[i].mean()) for i, s in enumerate(plan.train_seeds)},
        }
        if method != BASELINE:
            mean, lo, hi = paired_difference(outcomes, base)
            row["minus_baseline"] = {"mean": mean, "ci95": [lo, hi]}
        rows[method] = row
    plan_json = {k: v for k, v in plan.__dict__.items()}
    return {"schema": "xr1.bench/2", "plan": plan_json, "methods": rows}


def _reach(out: Path, method: str, seed: int, robot: str, task: str) -> float | None:
    res = json.loads((method_root(out, method, seed) / f"deploy-{robot}-{task}" / "results.json").read_text())
    return res["aggregate"].get("median_reach_mm")


def markdown(table: dict) -> str:
    methods = table["methods"]
    pairs = list(next(iter(methods.values()))["pairs"])
    head = "| method | " + " | ".join(pairs) + " | average | minus baseline [95 % CI] |"
    lines = [head, "|---" * (len(pairs) + 3) + "|"]
    for method, row in methods.items():
        cells = [f"{100 * row['pairs'][p]['success_rate']:.0f}" for p in pairs]
        diff = row.get("minus_baseline")
        d = (
            "–"
            if diff is None
            else f"{100 * diff['mean']:+.1f} [{100 * diff['ci95'][0]:+.1f}, {100 * diff['ci95'][1]:+.1f}]"
        )
        lines.append(f"| {method} | " + " | ".join(cells) + f" | {100 * row['average']:.1f} | {d} |")
    plan = table["plan"]
    n = next(iter(next(iter(methods.values()))["pairs"].values()))["episodes"]
    lines += [
        "",
        f"Success % over {n} episodes per cell ({len(plan['train_seeds'])} training seed(s) x "
        f"{plan['eval_episodes']} unseen eval seeds, the same for every method); the difference to the baseline is a "
        "paired bootstrap over training seeds and eval episodes. Wilson intervals per cell in results.json.",
    ]
    if any(c.get("median_reach_mm") is not None for row in methods.values() for c in row["pairs"].values()):
        lines += ["", "| method | " + " | ".join(pairs) + " |", "|---" * (len(pairs) + 1) + "|"]
        for method, row in methods.items():
            cells = [_mm(row["pairs"][p].get("median_reach_mm")) for p in pairs]
            lines.append(f"| {method} | " + " | ".join(cells) + " |")
        lines += ["", "Median closest approach of a gripper to the object it must reach first [mm] (reach_mm)."]
    return "\n".join(lines) + "\n"


def _mm(value: float | None) -> str:
    return "–" if value is None else f"{value:.0f}"


def run_bench(plan: BenchPlan, out: Path, jobs: int, log: Callable[[str], None]) -> None:
    """Run the suite: the recordings here, then the training seeds one after another (``jobs`` 1) or up to
    ``jobs`` of them side by side, each in a process of its own with its own log (OUT/logs/seed-S.log).

    Why processes: a training step uses one torch thread well on a small machine (pipeline.share_cores), so on 2
    cores two seeds side by side finish in about the time of one; their steps share nothing but the recordings."""
    for step in record_steps(plan, out):
        _timed(step, log)
    if jobs == 1 or len(plan.train_seeds) == 1:
        for seed in plan.train_seeds:
            for step in seed_steps(plan, out, seed):
                _timed(step, log)
        return
    logs = out / "logs"
    logs.mkdir(exist_ok=True)
    threads = max(1, (os.cpu_count() or 2) // jobs // 2)
    ctx = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(max_workers=jobs, mp_context=ctx) as pool:
        running = {}
        for seed in plan.train_seeds:
            path = logs / f"seed-{seed}.log"
            log(f"[bold]▶ training seed {seed}[/bold] in its own process ({threads} torch thread): log {path}")
            running[pool.submit(_seed_worker, plan, out, seed, threads, path)] = seed
        last: dict[int, str] = {}
        while running:
            done, _ = concurrent.futures.wait(running, timeout=30)
            for seed in running.values():
                line = _last_step(logs / f"seed-{seed}.log")
                if line and line != last.get(seed):
                    log(f"  seed {seed}: {line}")
                    last[seed] = line
            for future in done:
                seed = running.pop(future)
                try:
                    minutes = future.result() / 60
                except XR1Error as e:
                    raise XR1Error(f"training seed {seed}: {e} (log: {logs / f'seed-{seed}.log'})") from None
                log(f"[dim]  training seed {seed} finished ({minutes:.1f} min)[/dim]")


def _timed(step: Step, log: Callable[[str], None]) -> None:
    seconds = run_steps([step], log)
    log(f"[dim]  ({seconds[step.name]:.0f} s)[/dim]")


def _seed_worker(plan: BenchPlan, out: Path, seed: int, threads: int, log_path: Path) -> float:
    """One training seed's steps in this (spawned) process, its output appended to ``log_path``; seconds taken."""
    import sys
    import time

    import torch
    from rich.console import Console

    with open(log_path, "a", buffering=1) as f:
        os.dup2(f.fileno(), 1)
        os.dup2(f.fileno(), 2)
        sys.stdout.reconfigure(line_buffering=True)  # type: ignore[union-attr]
        if "OMP_NUM_THREADS" not in os.environ:
            torch.set_num_threads(threads)
        console = Console(file=sys.stdout, width=120)
        start = time.perf_counter()
        for step in seed_steps(plan, out, seed):
            _timed(step, console.print)
        return time.perf_counter() - start


def _last_step(path: Path) -> str:
    """The newest "▶ step" line of a seed's log, for the parent's progress lines."""
    if not path.is_file():
        return ""
    lines = [line for line in path.read_text(errors="replace").splitlines() if line.startswith("▶ ")]
    return lines[-1][2:].split(": xr1 ")[0] if lines else ""
