"""`xr1 demo`: the smallest honest run of the whole system on one task.

What a user of a released model does: scripted demonstrations of the task -> stage 3 (finetune) of a base model
(the shipped ``checkpoints/xr1-sim-base``: stages 1 and 2 trained once across robots and tasks; ``--base CKPT``
another) -> closed-loop deploy on unseen seeds in simulation, then the success rate. ``--from-scratch``: all three
stages on the task's demonstrations (stage 1 codes -> stage 2 pretrain -> stage 3). Every step is an `xr1`
command, printed before it runs.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
from dataclasses import dataclass
from pathlib import Path

import typer

from xr1cli.cli import checks
from xr1cli.cli.common import console
from xr1cli.cli.helptext import examples
from xr1cli.deploy.chunking import DEFAULT_CHUNKING
from xr1cli.errors import UsageError, unknown_choice
from xr1cli.pipeline import Step, cli, record_step, run_steps, share_cores, training_done

DEMO_OUT = Path("demo_out")
CHECKPOINTS = Path(__file__).resolve().parents[2] / "checkpoints"  # the repository's (an editable install's)
BASE_MODELS = {"both": CHECKPOINTS / "xr1-sim-base", "none": CHECKPOINTS / "xr1-sim-base-nouvmc"}


@dataclass(frozen=True)
class DemoPlan:
    """The demo's budget. The defaults fit in about 15 minutes on a 2-core CPU machine."""

    robot: str = "ur5e"
    task: str = "press_button"  # the easiest task: one reach and press (docs/demo.md)
    episodes: int = 150  # scripted demonstrations (seeds 0..episodes-1)
    preset_codes: str = "cpu"
    preset_policy: str = "cpu"
    codes_steps: int = 60
    pretrain_steps: int = 100
    finetune_steps: int = 1500
    finetune_lr: float | None = None  # None: the preset's
    chunking: str = DEFAULT_CHUNKING
    eval_episodes: int = 50
    # the reporting block (xr1cli.deploy.evaluate.REPORTING_EVAL_SEED, not imported here: a test keeps them equal):
    # the demo's budgets were chosen on the choosing block, so the figure it prints is measured on the other one
    eval_seed: int = 200_000
    train_seed: int = 0  # every training stage's --seed: the run is a function of it (recording and eval seeds fixed)
    uvmc: str = "both"  # none: the same policy without latent tokens and without stage 1 (the baseline)
    action_head: str | None = None  # None: the preset's (flow or regression, docs/policy.md)
    base: Path | None = None  # stage 3 starts from this policy checkpoint; None: from scratch (stages 1 and 2 first)
    # stage 3 of a base keeps the base's image stem and runs each frame through it once (finetune --freeze-stem:
    # 3.1x the samples/s; docs/policy.md, "Training speed"), on the tasks where it cost no significant success
    freeze_stem: bool = False

    @staticmethod
    def from_base(base: Path, task: str) -> DemoPlan:
        """Fine-tune a shipped base model: stages 1 and 2 are already paid for, so the budget goes to stage 3
        (the task's, as measured: :data:`BASE_BUDGETS`)."""
        b = BASE_BUDGETS[task]
        return DemoPlan(
            task=task, base=base, episodes=b.episodes, finetune_steps=b.finetune_steps, freeze_stem=b.freeze_stem
        )

    @property
    def method(self) -> str:
        name = "XR-1" if self.uvmc == "both" else "baseline without UVMC (--uvmc none)"
        return f"{name}, fine-tuned from {self.base}" if self.base else f"{name}, from scratch (stages 1-3)"

    @staticmethod
    def quick() -> DemoPlan:
        """A minute-long smoke run of the same pipeline (tiny models from scratch, or a few steps of a base model's
        stage 3; the success rate means nothing)."""
        return DemoPlan(
            task="press_button",
            episodes=3,
            preset_codes="tiny",
            preset_policy="tiny",
            codes_steps=20,
            pretrain_steps=20,
            finetune_steps=20,
            eval_episodes=2,
        )


@dataclass(frozen=True)
class TaskBudget:
    """What fine-tuning the base model on one task needs: demonstrations, stage-3 steps, whether the image stem
    may stay frozen (``finetune --freeze-stem``)."""

    episodes: int
    finetune_steps: int
    freeze_stem: bool = False


# Every task's, measured (README's task table, docs/demo.md). A frozen stem keeps press_button at
# 147/150 over three training seeds and 3.1x faster; it drops pick_place from 33/50 to 4/50 (its grasp needs
# the image features trained on the cube), so it is only where it was measured harmless.
BASE_BUDGETS = {
    "press_button": TaskBudget(100, 1000, freeze_stem=True),
    "pick_place": TaskBudget(150, 3000),  # a grasp and a place: 3x the steps
    "stack": TaskBudget(150, 3000),  # pick_place's budget; placing on a cube needs more (README's task table)
    "open_drawer": TaskBudget(50, 1500),  # held out of the base: 93/100 over two training seeds
    "handover": TaskBudget(150, 3000),  # two arms (--robot ur5e_dual): 25/50 at 3,000 steps, 0/25 at 1,000
}


def demo_steps(plan: DemoPlan, out: Path) -> list[Step]:
    data, codes, pre, fine, dep = (out / n for n in ("episodes", "codes", "pretrain", "finetune", "deploy"))
    record = cli(
        "record", robot=plan.robot, task=plan.task, teleop="scripted", episodes=plan.episodes, seed=0, out=data
    )
    seed = plan.train_seed
    deploy = cli(
        "deploy", "--overwrite", backend="sim", checkpoint=fine, task=plan.task, robot=plan.robot, episodes=plan.eval_episodes,
        seed=plan.eval_seed, out=dep, chunking=plan.chunking,
    )  # fmt: skip
    lr = {} if plan.finetune_lr is None else {"lr": plan.finetune_lr}
    if plan.base is not None:
        # the base's backbone, a fresh action expert: 100 % where the base's own expert gave 60 % (docs/base-model.md)
        finetune = cli(
            "finetune",
            "--fresh-expert",
            *(["--freeze-stem"] if plan.freeze_stem else []),
            data=data,
            out=fine,
            steps=plan.finetune_steps,
            seed=seed,
            **{"from": plan.base},
            **lr,
        )
        return [
            record_step("record demonstrations", record, data),
            Step("stage 3: finetune the base model", finetune, done=lambda: training_done(fine), resumable=fine),
            Step("deploy in simulation", deploy),
        ]
    learn = cli("learn-codes", data=data, out=codes, preset=plan.preset_codes, steps=plan.codes_steps, seed=seed)
    codes_opt = {} if plan.uvmc == "none" else {"codes": codes}
    head = {} if plan.action_head is None else {"action_head": plan.action_head}
    pretrain = cli(
        "pretrain", data=data, out=pre, preset=plan.preset_policy, steps=plan.pretrain_steps, seed=seed,
        uvmc=plan.uvmc, **codes_opt, **head,
    )  # fmt: skip
    finetune = cli("finetune", data=data, out=fine, steps=plan.finetune_steps, seed=seed, **{"from": pre}, **lr)
    stage1 = [] if plan.uvmc == "none" else [
        Step("stage 1: learn codes", learn, done=lambda: training_done(codes), resumable=codes)
    ]  # fmt: skip
    return [
        record_step("record demonstrations", record, data),
        *stage1,
        Step("stage 2: pretrain", pretrain, done=lambda: training_done(pre), resumable=pre),
        Step("stage 3: finetune", finetune, done=lambda: training_done(fine), resumable=fine),
        Step("deploy in simulation", deploy),
    ]


EXAMPLES = examples(
    ("The default: press_button on the UR5e, fine-tuned from the shipped base model", "xr1 demo"),
    ("A smoke run of the same pipeline (its success rate means nothing)", "xr1 demo --quick --out /tmp/demo"),
    ("Another task at its budget, another training seed", "xr1 demo --task open_drawer --seed 1 --out demo_drawer"),
    ("A two-arm task", "xr1 demo --task handover --robot ur5e_dual --out demo_handover"),
    ("All three stages on the task's demonstrations, no base model", "xr1 demo --from-scratch --out demo_scratch"),
)


def register(app: typer.Typer) -> None:
    @app.command(
        help="The whole system on one task: scripted demonstrations, stage 3 of the shipped base model "
        "(--from-scratch: stages 1 -> 2 -> 3), deploy on unseen seeds in simulation, the success rate. Interrupted? "
        "Run it again: finished steps are kept.",
        epilog=EXAMPLES,
    )
    def demo(
        out: Path = typer.Option(DEMO_OUT, "--out", help="Output folder (episodes, checkpoints, deploy results)."),
        quick: bool = typer.Option(
            False, "--quick", help="A smoke run: a few steps of the base (--from-scratch: tiny models)."
        ),
        from_scratch: bool = typer.Option(
            False, "--from-scratch", help="Train all three stages on the task's demonstrations instead of a base."
        ),
        fresh: bool = typer.Option(False, "--fresh", help="Delete --out first and start over."),
        seed: int = typer.Option(0, "--seed", help="Training seed of every stage (the run is a function of it)."),
        uvmc: str = typer.Option(
            "both", "--uvmc", help="both (XR-1) | none: the baseline, the same policy without UVMC or stage 1."
        ),
        base: Path = typer.Option(
            None,
            "--base",
            show_default="checkpoints/xr1-sim-base; --uvmc none: checkpoints/xr1-sim-base-nouvmc",
            help="The base model to fine-tune.",
        ),
        task: str = typer.Option(DemoPlan.task, "--task", callback=checks.task, help="Task (see `xr1 tasks list`)."),
        robot: str = typer.Option(
            DemoPlan.robot, "--robot", callback=checks.robot, help="Robot (see `xr1 robots list`)."
        ),
        action_head: str = typer.Option(
            None,
            "--action-head",
            callback=checks.action_head,
            show_default="the preset's",
            help="--from-scratch: flow | regression.",
        ),
    ) -> None:
        if uvmc not in ("both", "none"):
            raise unknown_choice("demo --uvmc", uvmc, ("both", "none"))
        given = {"task": task, "robot": robot} | ({} if action_head is None else {"action_head": action_head})
        _check_pairing(robot, task)
        if from_scratch and base is not None:
            raise UsageError(f"--base {base} and --from-scratch exclude each other: stage 3 of a base, or all three")
        plan = _plan(quick, None if from_scratch else base or BASE_MODELS[uvmc], uvmc, task)
        if plan.base is not None and "action_head" in given:
            raise UsageError("--action-head is the base model's; it can only be chosen with --from-scratch")
        plan = dataclasses.replace(plan, train_seed=seed, uvmc=uvmc, **given)
        share_cores()
        if fresh and out.exists():
            shutil.rmtree(out)
        out.mkdir(parents=True, exist_ok=True)
        _claim_folder(out, plan)
        seconds = run_steps(demo_steps(plan, out), console.print)
        results = json.loads((out / "deploy" / "results.json").read_text())
        agg = results["aggregate"]
        lo, hi = agg["ci95"]
        headline = (
            f"{plan.task} on {plan.robot}: {agg['successes']}/{agg['episodes']} unseen seeds succeeded = "
            f"{100 * agg['success_rate']:.0f} % (95 % CI {100 * lo:.0f}-{100 * hi:.0f} %), training seed {seed}"
        )
        codebook = _codebook_lines(out / "codes") if uvmc == "both" and plan.base is None else []
        summary = [f"# xr1 demo{' (--quick)' if quick else ''}: {plan.method}", "", headline, "", *codebook]
        summary += ["", "| step | seconds |", "|---|---|", *(f"| {name} | {s:.0f} |" for name, s in seconds.items())]
        (out / "summary.md").write_text("\n".join(summary) + "\n")
        console.print(f"[bold green]{headline}[/bold green] ({plan.method})")
        console.print(f"total {sum(seconds.values()) / 60:.1f} min; summary: {out / 'summary.md'}")


def _plan(quick: bool, base: Path | None, uvmc: str, task: str) -> DemoPlan:
    """The demo's recipe: stage 3 of ``base`` at ``task``'s budget, or (None) all three stages (--quick: the same,
    a tiny budget)."""
    if base is None:
        return DemoPlan.quick() if quick else DemoPlan()
    if not (base / "config.json").is_file():
        raise UsageError(f"--base {base}: no checkpoint there (config.json missing)")
    trained = json.loads((base / "config.json").read_text()).get("model", {}).get("uvmc", "both")
    if (trained == "none") != (uvmc == "none"):
        other = BASE_MODELS["none" if uvmc == "none" else "both"]
        raise UsageError(f"--base {base} was trained with --uvmc {trained}, not {uvmc} (the shipped one: {other})")
    return dataclasses.replace(DemoPlan.quick(), base=base) if quick else DemoPlan.from_base(base, task)


def _claim_folder(out: Path, plan: DemoPlan) -> None:
    """The folder's kept steps belong to one plan: a run of another one (seed, task, method) is refused, never mixed."""
    mine = json.dumps(dataclasses.asdict(plan), default=str, sort_keys=True)
    marker = out / "plan.json"
    if marker.is_file() and marker.read_text() != mine:
        raise UsageError(f"{out} holds a demo run of another plan (task, seed or method); use --fresh or another --out")
    marker.write_text(mine)


def _check_pairing(robot: str, task: str) -> None:
    """Before anything runs: the robot has the arms the task needs (one line otherwise)."""
    from xr1cli.robots.description import load_robot
    from xr1cli.sim.tasks import get_task, require_supported

    require_supported(load_robot(robot), get_task(task))


def code_check_lines(codes: Path) -> list[str]:
    """The per-position code check a finished stage-1 run wrote (``code_check.json``), as lines; [] without it."""
    from xr1cli.models.code_usage import CodeCheck

    path = codes / "code_check.json"
    return CodeCheck.from_dict(json.loads(path.read_text())).lines() if path.is_file() else []


def _codebook_lines(codes: Path) -> list[str]:
    """Stage 1's codebook: from which step it quantized, and its usage and perplexity at the last logged step."""
    from xr1cli.models.quantizer import collapse_note

    rows = [json.loads(line) for line in (codes / "metrics.jsonl").read_text().splitlines() if line.strip()]
    last = rows[-1] if rows else {}
    active = sum(r.get("codebook_active", 0.0) for r in rows) / max(1, len(rows))
    lines = [f"Stage-1 codebook active in {100 * active:.0f} % of the logged steps."]
    model = json.loads((codes / "config.json").read_text())["model"]
    for branch in ("motion", "vision"):
        if f"{branch}_usage" in last:
            note = collapse_note(last[f"{branch}_usage"], model["quantizer"]["entries"], model["n_codes"])
            lines.append(
                f"{branch} codes at step {last['step']}: {100 * last[f'{branch}_usage']:.0f} % of the entries used, "
                f"perplexity {last[f'{branch}_perplexity']:.1f} {note}".rstrip()
            )
    return lines + code_check_lines(codes)
