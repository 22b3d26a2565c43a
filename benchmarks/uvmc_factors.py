"""What UVMC adds, separated from the action expert's start: the 2 x 2 of docs/bench.md ("UVMC and the expert").

Factors, at the base model's recipe (docs/base-model.md: the 12 robot x task pairings, `cpu` presets, stage 2
2,000 steps) with stage 1 at 1,500 steps (at 600 the fixed stage 1 left front-camera code positions constant on
fresh windows; docs/stage1.md):

- L_uvmc on (`pretrain --uvmc both`) or off (`--uvmc none`);
- the stage-2 action expert from the stage-1 motion decoder (`--expert-init stage1`) or random (`random`).

Every cell gets the same architecture (sizes from the stage-1 checkpoint), data, steps and seeds. Each
pretraining seed s has its own stage-1 run (`learn-codes --seed s`), shared by that seed's cells. Read-outs per
base, each with stage-3 seeds R, on the reporting block of evaluation seeds (200000.., never used to choose
anything; docs/deploy.md):

- press_button: the demo's stage 3 (100 demonstrations, `finetune --fresh-expert --freeze-stem`, 1,000 steps),
  deployed with `guided:10` and `replan:10`;
- held-out open_drawer: 20 demonstrations, `finetune --fresh-expert`, 1,500 steps, `guided:10`;
- the backbone probe (`benchmarks/backbone_probe.py`) of each base and of an untrained model of the same config:
  how much its image pathway's features vary with the scene and how linearly they encode the button's xy.

Effects (main effects and the interaction, in points of success) come with a hierarchical bootstrap that
resamples pretraining runs within each cell, then stage-3 seeds, then evaluation episodes (shared by every cell:
paired): the interval contains the variance of pretraining, the unit this experiment replicates.

Usage: `.venv/bin/python benchmarks/uvmc_factors.py --out DIR [--seeds 0 1] [--stage3-seeds 0 1]
[--readouts press_button open_drawer]`; `--smoke`: tiny presets, a few steps, two pairings, one seed (the suite's
check that this script runs). Every unit is a folder: rerun with the same --out to continue where it stopped.
Writes OUT/factors.json and prints the table. On the 2-core development VM the full plan is roughly: recording
20 min, stage 1 2 x 20 min, stage 2 8 x 12-20 min, stage 3 and deploys 32 x 4-8 min.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from dataclasses import dataclass
from itertools import product
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._xr1 import in_process, xr1  # noqa: E402
from xr1cli.deploy.evaluate import REPORTING_EVAL_SEED  # noqa: E402
from xr1cli.pipeline import training_done  # noqa: E402

# The base model's mix (docs/base-model.md): (task, robot, episodes); the 60-episode pairings are lit differently.
BASE_MIX = (
    ("press_button", "ur5e", 150), ("pick_place", "ur5e", 150), ("stack", "ur5e", 150),
    ("handover", "ur5e_dual", 150), ("pick_place", "ur5e_dual", 60), ("press_button", "ur5e_dual", 60),
    ("pick_place", "agilex_dual", 60), ("press_button", "agilex_dual", 60), ("handover", "agilex_dual", 60),
    ("pick_place", "franka_dual", 60), ("stack", "franka_dual", 60), ("pick_place", "humanoid_upper", 60),
)  # fmt: skip
CELLS = tuple(product(("both", "none"), ("stage1", "random")))  # (uvmc, expert init)


@dataclass(frozen=True)
class Plan:
    mix: tuple[tuple[str, str, int], ...] = BASE_MIX
    preset: str = "cpu"
    codes_steps: int = 1500
    pretrain_steps: int = 2000
    # read-out -> (demonstrations, stage-3 steps, freeze stem, chunkings)
    readouts: tuple[tuple[str, int, int, bool, tuple[str, ...]], ...] = (
        ("press_button", 100, 1000, True, ("guided:10", "replan:10")),
        ("open_drawer", 20, 1500, False, ("guided:10",)),
    )
    eval_episodes: int = 50
    probe_seeds: int = 60  # backbone probe: episodes (seeds 300000..) and frames per episode
    probe_frames: int = 4

    @staticmethod
    def smoke() -> Plan:
        return Plan(
            mix=(("press_button", "ur5e", 2),), preset="tiny", codes_steps=20, pretrain_steps=10,
            readouts=(("press_button", 2, 5, False, ("guided:10",)),), eval_episodes=1, probe_seeds=4, probe_frames=2,
        )  # fmt: skip


def record(out: Path, task: str, robot: str, episodes: int, lit: bool) -> Path:
    folder = out / f"{task}-{robot}-{episodes}"
    if not (folder / ".done").exists():
        perturb = ["--perturb", "lighting"] if lit else []
        xr1("record", "--robot", robot, "--task", task, "--teleop", "scripted", "--episodes", episodes, "--seed", 0,
            "--out", folder, *perturb)  # fmt: skip
        (folder / ".done").write_text("")
    return folder


def train_once(folder: Path, *argv: object) -> Path:
    if not training_done(folder):
        resume = ["--resume"] if (folder / "training_state").exists() else []
        xr1(*argv, "--out", folder, "--no-progress", *resume)
    return folder


def pretrain_seed(plan: Plan, out: Path, data: list[Path], seed: int) -> dict[tuple[str, str], Path]:
    mix = [a for d in data for a in ("--data", d)]
    root = out / f"pretrain-seed{seed}"
    codes = train_once(root / "codes", "learn-codes", *mix, "--preset", plan.preset, "--steps", plan.codes_steps,
                       "--seed", seed)  # fmt: skip
    return {
        (uvmc, init): train_once(
            root / f"{uvmc}-{init}",
            "pretrain",
            *mix,
            "--codes",
            codes,
            "--uvmc",
            uvmc,
            "--expert-init",
            init,
            "--preset",
            plan.preset,
            "--steps",
            plan.pretrain_steps,
            "--seed",
            seed,
        )  # fmt: skip
        for uvmc, init in CELLS
    }


def readout(plan: Plan, out: Path, base: Path, spec: tuple, data: Path, seed: int) -> dict[str, list[bool]]:
    """{chunking: per-episode success} of one base's stage 3 on one task, stage-3 seed ``seed``."""
    task, _, steps, freeze, chunkings = spec
    fine = train_once(base / "readouts" / f"{task}-seed{seed}", "finetune", "--from", base, "--fresh-expert",
                      *(["--freeze-stem"] if freeze else []), "--data", data, "--steps", steps, "--seed", seed)  # fmt: skip
    results = {}
    for chunking in chunkings:
        dep = fine / f"deploy-{chunking.replace(':', '')}"
        if not (dep / "results.json").exists():
            xr1("deploy", "--checkpoint", fine, "--task", task, "--robot", "ur5e", "--episodes", plan.eval_episodes,
                "--seed", REPORTING_EVAL_SEED, "--chunking", chunking, "--videos", 0, "--out", dep, "--overwrite")  # fmt: skip
        results[chunking] = [bool(e["success"]) for e in json.loads((dep / "results.json").read_text())["episodes"]]
    return results


class Probes:
    """Read-out (c): the backbone probe of a base (BASE/probe.json) and of the untrained reference, built from the
    first base's config (OUT/probe-untrained.json). The scenes are rendered once, and only if a result is missing."""

    def __init__(self, plan: Plan, out: Path) -> None:
        self.plan, self.out = plan, out
        self._scenes = None

    def _probe(self, path: Path, make_policy) -> dict:  # noqa: ANN001 (a callable returning the Policy)
        from benchmarks.backbone_probe import PROBE_SEED, probe_policy, render_scenes

        if not path.exists():
            if self._scenes is None:
                seeds = range(PROBE_SEED, PROBE_SEED + self.plan.probe_seeds)
                self._scenes = render_scenes("ur5e", "press_button", "button", seeds, self.plan.probe_frames, 96)
            path.write_text(json.dumps(probe_policy(make_policy(), self._scenes), indent=1))
        return json.loads(path.read_text())

    def of(self, base: Path) -> dict:
        from xr1cli.policy import Policy

        return self._probe(base / "probe.json", lambda: Policy.from_checkpoint(base))

    def untrained(self, like: Path) -> dict:
        from benchmarks.backbone_probe import untrained_policy

        return self._probe(self.out / "probe-untrained.json", lambda: untrained_policy(like))


def effects(s: np.ndarray, draws: int = 10_000, seed: int = 0) -> dict[str, tuple[float, float, float]]:
    """Main effects and interaction [points] with a hierarchical bootstrap 95 % interval.

    ``s``: success (uvmc 2, init 2, pretraining seeds P, stage-3 seeds R, episodes E), index 0 = on/stage1.
    """

    def point(x: np.ndarray) -> dict[str, float]:
        m = x.reshape(2, 2, -1).mean(-1) * 100  # (uvmc, init)
        return {
            "L_uvmc (on - off)": float((m[0] - m[1]).mean()),
            "stage-1 expert (stage1 - random)": float((m[:, 0] - m[:, 1]).mean()),
            "interaction": float((m[0, 0] - m[1, 0]) - (m[0, 1] - m[1, 1])),
        }

    rng = np.random.default_rng(seed)
    _, _, p, r, e = s.shape
    boot: dict[str, list[float]] = {k: [] for k in point(s)}
    for _ in range(draws):
        ep = rng.integers(0, e, e)  # the same episodes for every cell: paired
        cells = np.empty((2, 2, p, r, e))
        for i, j in product(range(2), range(2)):
            runs = rng.integers(0, p, p)
            seeds = rng.integers(0, r, (p, r))
            cells[i, j] = s[i, j][runs[:, None], seeds][..., ep]
        for k, v in point(cells).items():
            boot[k].append(v)
    est = point(s)
    return {k: (est[k], *np.percentile(boot[k], [2.5, 97.5]).tolist()) for k in est}


def run(plan: Plan, out: Path, seeds: list[int], stage3_seeds: list[int], draws: int) -> dict:
    data = [record(out / "data", t, r, n, lit=n == 60) for t, r, n in plan.mix]
    tasks = {spec[0]: record(out / "data", spec[0], "ur5e", spec[1], lit=False) for spec in plan.readouts}
    probes, bases = Probes(plan, out), {}
    for s in seeds:
        bases[s] = pretrain_seed(plan, out, data, s)
        for base in bases[s].values():  # probed as soon as its seed's bases exist: no stage 3 waits on it
            probes.of(base)
    report: dict = {"plan": str(plan), "seeds": seeds, "stage3_seeds": stage3_seeds, "readouts": {}}
    report["probe"] = {
        "untrained": probes.untrained(bases[seeds[0]][CELLS[0]]),
        "cells": {f"{u}/{i}": [probes.of(bases[p][(u, i)]) for p in seeds] for u, i in CELLS},
    }
    for spec in plan.readouts:
        for chunking in spec[4]:
            s = np.array([
                [[[readout(plan, out, bases[p][(u, i)], spec, tasks[spec[0]], r)[chunking] for r in stage3_seeds]
                  for p in seeds] for i in ("stage1", "random")] for u in ("both", "none")
            ], dtype=float)  # fmt: skip
            cells = {f"{u}/{i}": float(s[a, b].mean() * 100) for a, u in enumerate(("both", "none"))
                     for b, i in enumerate(("stage1", "random"))}  # fmt: skip
            report["readouts"][f"{spec[0]} {chunking}"] = {
                "cells": cells,
                "per_run": s.mean(axis=(3, 4)).tolist(),
                "effects": effects(s, draws),
            }
    (out / "factors.json").write_text(json.dumps(report, indent=1))
    return report


def table(report: dict) -> str:
    lines = ["| read-out | XR-1 (on, stage1) | on, random | off, stage1 | off, random | L_uvmc | expert | interaction |",
             "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for name, r in report["readouts"].items():
        c, e = r["cells"], r["effects"]
        fx = [f"{v:+.0f} [{lo:+.0f}, {hi:+.0f}]" for v, lo, hi in e.values()]
        lines.append(f"| {name} | {c['both/stage1']:.0f} % | {c['both/random']:.0f} % | {c['none/stage1']:.0f} % | "
                     f"{c['none/random']:.0f} % | " + " | ".join(fx) + " |")  # fmt: skip
    return "\n".join(lines)


def probe_table(probe: dict, features: tuple[str, ...] = ("stem flat", "backbone flat")) -> str:
    """Read-out (c) per base, the mean over pretraining seeds, beside the untrained reference."""
    lines = [
        "| base | features | between episodes | R^2 x, y (all frames) | R^2 x, y (reset) |",
        "|---|---|---|---|---|",
    ]
    rows = {"untrained": [probe["untrained"]], **probe["cells"]}
    for name, runs in rows.items():
        for feat in features:
            between = np.mean([r[feat]["between_fraction"] for r in runs]) * 100
            (ax, ay), (rx, ry) = (np.mean([r[feat][k] for r in runs], axis=0) for k in ("r2", "r2_reset"))
            lines.append(f"| {name} | {feat} | {between:.1f} % | {ax:+.2f}, {ay:+.2f} | {rx:+.2f}, {ry:+.2f} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1], help="pretraining seeds (each its stage 1)")
    ap.add_argument("--stage3-seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--draws", type=int, default=10_000)
    ap.add_argument("--smoke", action="store_true")
    a = ap.parse_args(argv)
    if a.smoke:
        with tempfile.TemporaryDirectory() as tmp, in_process():
            report = run(Plan.smoke(), Path(tmp), [0], [0], draws=50)
    else:
        if a.out is None:
            ap.error("--out is required (or --smoke)")
        report = run(Plan(), a.out, a.seeds, a.stage3_seeds, a.draws)
    print(table(report))
    print(probe_table(report["probe"]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
