"""`xr1 bench`: the paper's comparison (Tables 1-2) reproduced in simulation, end to end, with equal budgets.

For a suite of (robot, task) pairs: scripted demonstrations per pair; one stage-1 run on all of them; per method a
stage-2 run on the whole mixture (cross-task, cross-embodiment where the suite has several robots), then a
stage-3 run and a closed-loop evaluation on unseen seeds per pair. Methods: XR-1 (UVMC both) and the baseline
without latent tokens (`--uvmc none`, a pi0-style policy); with ablations also motion-only, vision-only and
XR-1 on codes learned without the alignment loss. Every method gets the same steps, data and seeds.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from xr1cli.pipeline import Step, cli, record_step, training_done

METHODS = {  # name -> (stage-2 --uvmc, codes run)
    "XR-1": ("both", "codes"),
    "baseline (no UVMC)": ("none", None),
}
ABLATIONS = {
    "XR-1 motion-only": ("motion-only", "codes"),
    "XR-1 vision-only": ("vision-only", "codes"),
    "XR-1 w/o alignment": ("both", "codes-noalign"),
}


@dataclass(frozen=True)
class BenchPlan:
    pairs: tuple[tuple[str, str], ...]  # (robot, task)
    episodes: int  # demonstrations per pair
    codes_steps: int
    pretrain_steps: int
    finetune_steps: int
    eval_episodes: int
    eval_seed: int = 100_000
    preset: str = "cpu"
    ablations: bool = False
    methods: dict[str, tuple[str, str | None]] = field(default_factory=dict)

    def all_methods(self) -> dict[str, tuple[str, str | None]]:
        return {**METHODS, **(ABLATIONS if self.ablations else {})}


# Sized from the demo's measurements (docs/demo.md) to fit 30 minutes on 2 cores: measured 27.0 min wall, 22 CPU-min
# (2026-12-12, the 2-core development VM, with other jobs beside it; docs/bench.md).
QUICK = BenchPlan(
    pairs=(("ur5e", "press_button"), ("ur5e_dual", "press_button")),
    episodes=100, codes_steps=60, pretrain_steps=200, finetune_steps=600, eval_episodes=20,
)  # fmt: skip
# Not run here: ~9 h on the 2-core VM at the quick run's per-step rates (docs/bench.md).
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
)


def slug(text: str) -> str:
    return "".join(c if c.isalnum() else "-" for c in text.lower()).strip("-").replace("--", "-")


def bench_steps(plan: BenchPlan, out: Path) -> list[Step]:
    data = {p: out / "data" / f"{p[0]}-{p[1]}" for p in plan.pairs}
    quiet = "--no-progress"
    steps = [
        record_step(
            f"record {robot}/{task}",
            cli("record", robot=robot, task=task, teleop="scripted", episodes=plan.episodes, seed=0, out=folder),
            folder,
        )
        for (robot, task), folder in data.items()
    ]
    folders = list(data.values())
    for codes in sorted({c for _, c in plan.all_methods().values() if c}):
        run = out / codes
        flags = (quiet, "--no-align") if codes == "codes-noalign" else (quiet,)
        learn = cli("learn-codes", *flags, data=folders, out=run, preset=plan.preset, steps=plan.codes_steps)
        steps.append(Step(f"stage 1 ({codes})", learn, done=lambda r=run: training_done(r), resumable=run))
    for method, (uvmc, codes) in plan.all_methods().items():
        root = out / slug(method)
        pre = root / "pretrain"
        codes_opt = {"codes": out / codes} if codes else {}
        pretrain = cli(
            "pretrain", quiet, data=folders, out=pre, preset=plan.preset, uvmc=uvmc, steps=plan.pretrain_steps,
            **codes_opt,
        )  # fmt: skip
        steps.append(Step(f"{method}: stage 2", pretrain, done=lambda r=pre: training_done(r), resumable=pre))
        for (robot, task), folder in data.items():
            fine, dep = root / f"finetune-{robot}-{task}", root / f"deploy-{robot}-{task}"
            finetune = cli("finetune", quiet, data=folder, out=fine, steps=plan.finetune_steps, **{"from": pre})
            deploy = cli(
                "deploy", checkpoint=fine, task=task, robot=robot, episodes=plan.eval_episodes, seed=plan.eval_seed,
                out=dep, videos=1,
            )  # fmt: skip
            steps.append(
                Step(
                    f"{method}: stage 3 {robot}/{task}", finetune, done=lambda r=fine: training_done(r), resumable=fine
                )
            )
            steps.append(Step(f"{method}: deploy {robot}/{task}", deploy, done=lambda d=dep: _evaluated(d, plan)))
    return steps


def _evaluated(folder: Path, plan: BenchPlan) -> bool:
    path = folder / "results.json"
    return path.is_file() and json.loads(path.read_text())["aggregate"]["episodes"] == plan.eval_episodes


def collect(plan: BenchPlan, out: Path) -> dict:
    """The results table as JSON: success % per method and pair, and the average."""
    rows = {}
    for method in plan.all_methods():
        cells = {}
        for robot, task in plan.pairs:
            path = out / slug(method) / f"deploy-{robot}-{task}" / "results.json"
            agg = json.loads(path.read_text())["aggregate"]
            cells[f"{robot}/{task}"] = {
                "success_rate": agg["success_rate"],
                "ci95": agg["ci95"],
                "episodes": agg["episodes"],
                "median_reach_mm": agg.get("median_reach_mm"),  # results written before it existed: None
            }
        rates = [c["success_rate"] for c in cells.values()]
        rows[method] = {"pairs": cells, "average": sum(rates) / len(rates)}
    return {
        "schema": "xr1.bench/1",
        "plan": {k: v for k, v in plan.__dict__.items() if k != "methods"},
        "methods": rows,
    }


def markdown(table: dict) -> str:
    methods = table["methods"]
    pairs = list(next(iter(methods.values()))["pairs"])
    lines = ["| method | " + " | ".join(pairs) + " | average |", "|---" * (len(pairs) + 2) + "|"]
    for method, row in methods.items():
        cells = [f"{100 * row['pairs'][p]['success_rate']:.0f}" for p in pairs]
        lines.append(f"| {method} | " + " | ".join(cells) + f" | {100 * row['average']:.1f} |")
    n = next(iter(next(iter(methods.values()))["pairs"].values()))["episodes"]
    lines.append("")
    lines.append(f"Success % over {n} unseen seeds per cell (95 % Wilson intervals in results.json).")
    if any(c.get("median_reach_mm") is not None for row in methods.values() for c in row["pairs"].values()):
        lines += ["", "| method | " + " | ".join(pairs) + " |", "|---" * (len(pairs) + 1) + "|"]
        for method, row in methods.items():
            cells = [_mm(row["pairs"][p].get("median_reach_mm")) for p in pairs]
            lines.append(f"| {method} | " + " | ".join(cells) + " |")
        lines += ["", "Median closest approach of a gripper to the object it must reach first [mm] (reach_mm)."]
    return "\n".join(lines) + "\n"


def _mm(value: float | None) -> str:
    return "–" if value is None else f"{value:.0f}"
