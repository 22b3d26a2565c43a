"""`xr1 pretrain` (stage 2) and `xr1 finetune` (stage 3): train the UVMC-guided policy."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import typer

from xr1cli.cli import checks
from xr1cli.cli.common import PRESET_DEFAULT, console
from xr1cli.cli.helptext import examples
from xr1cli.cli.training_options import RunOptions, data_spec, with_run_options
from xr1cli.errors import DataError, UsageError

PRETRAIN_HELP = """Stage 2: UVMC-guided cross-embodiment pretraining, L = L_uvmc + L_act.

[ZMO]/[ZVIS] tokens regress the frozen stage-1 codes of --codes (computed per batch); the action expert starts
from the stage-1 motion decoder and learns by flow matching. --uvmc none is the same policy without latent
tokens (a pi0-style baseline, no --codes needed). Runs under `torchrun --nproc-per-node N` unchanged.
"""

PRETRAIN_EXAMPLES = examples(
    (
        "Stage 2 on the codes of stage 1",
        "xr1 pretrain --codes runs/codes --data demos --out runs/pretrain --steps 2000",
    ),
    (
        "Cross-embodiment: two robots' data in one run",
        "xr1 pretrain --codes runs/codes --data demos-ur5e --data demos-franka --out runs/pretrain",
    ),
    (
        "The baseline without UVMC (no stage-1 checkpoint needed)",
        "xr1 pretrain --uvmc none --data demos --out runs/pretrain-nouvmc",
    ),
)

FINETUNE_HELP = """Stage 3: task post-training, L_act only (--keep-uvmc keeps L_uvmc).

--from is a stage-2/3 checkpoint (all weights), or a stage-1 checkpoint.

From stage 1 it is the paper's "DT" rows (Table 5): a fresh --preset backbone, the expert from the motion decoder,
trained on the task data with L_uvmc + L_act (--uvmc none: L_act only).
"""

FINETUNE_EXAMPLES = examples(
    (
        "Fine-tune the shipped base model on your demonstrations (as `xr1 demo` does)",
        (
            "xr1 finetune --from checkpoints/xr1-sim-base --fresh-expert --data demos --out runs/finetune",
            "--steps 1000",
        ),
    ),
    (
        "Stage 3 of your own stage-2 run",
        "xr1 finetune --from runs/pretrain --data demos --out runs/finetune",
    ),
    (
        "Stop at step 500 with a snapshot, later continue on the same schedule",
        "xr1 finetune --from runs/pretrain --data demos --out runs/finetune --stop-at 500",
    ),
    ("Continue it (or any interrupted run) from its last snapshot", "xr1 finetune --resume --out runs/finetune"),
)


def _given(**options: object) -> dict[str, object]:
    """The policy options the user gave (None: keep the preset's or the source checkpoint's)."""
    return {k: v for k, v in options.items() if v is not None}


def _preset(preset: str, uvmc: str, language_model: Path | None, overrides: dict[str, object]):
    from xr1cli.models.policy.config import get_policy_preset

    cfg = get_policy_preset(preset)
    lang = cfg.language
    if language_model is not None:
        lang = dataclasses.replace(lang, kind="hf", hf_path=str(language_model.resolve()))
    return dataclasses.replace(cfg, uvmc=uvmc, language=lang, **overrides).validate()


# Shared by both commands; finetuning a policy checkpoint keeps its values unless given.
_KEPT = " Finetuning a policy checkpoint keeps its value unless given."
STATE_NOISE = typer.Option(
    None,
    "--state-noise",
    min=0.0,
    show_default=PRESET_DEFAULT,
    help="Training noise on the normalized state (std)." + _KEPT,
)
IMAGE_SHIFT = typer.Option(
    None,
    "--image-shift",
    metavar="PX",
    min=0,
    show_default=PRESET_DEFAULT,
    help="Training augmentation: shift every camera image by up to PX pixels (its border repeated), a new shift "
    "per sample and step. Not with --freeze-stem." + _KEPT,
)
ALLOW_INACTIVE = typer.Option(
    False, "--allow-inactive-codes", help="Accept a stage-1 checkpoint whose codebook never quantized (refused)."
)
ACTION_HEAD = typer.Option(
    None,
    "--action-head",
    help="flow (flow matching, the paper) | regression (one deterministic pass, L1; ACT-style)." + _KEPT,
    show_default=PRESET_DEFAULT,
    callback=checks.action_head,
)
LANGUAGE_MODEL = typer.Option(None, "--language-model", help="Local transformers model (extra: hf).")


def _report(what: str, result) -> None:
    m = result.last_metrics
    shown = ", ".join(f"{k} {m[k]:.4g}" for k in ("loss", "action", "uvmc_motion", "uvmc_vision") if k in m)
    console.print(f"{what}: step {result.step} -> {result.out}" + (f" ({shown})" if shown else ""))


def _resume(out: Path, stage: str, run: RunOptions):
    from xr1cli.train.stage2 import run as train
    from xr1cli.train.stage2 import spec_from_run

    spec, tc = spec_from_run(out, stage)
    if run.steps is not None:
        tc = dataclasses.replace(tc, steps=run.steps)
    return train(spec, tc, out, resume=True, progress=not run.no_progress, stop_at=run.stop_at)


def _train(spec, out: Path, run: RunOptions):
    from xr1cli.train.stage2 import run as train

    return train(spec, run.train_config(spec.model), out, progress=not run.no_progress, stop_at=run.stop_at)


def register(app: typer.Typer) -> None:
    @app.command(help=PRETRAIN_HELP, epilog=PRETRAIN_EXAMPLES)
    @with_run_options
    def pretrain(
        codes: Path = typer.Option(
            None, "--codes", help="Stage-1 checkpoint (targets and expert initialisation).", callback=checks.checkpoint
        ),
        data: list[Path] = typer.Option(
            None,
            "--data",
            help="Episode folder (repeat for a cross-embodiment mix); required unless --resume.",
            callback=checks.existing_folders,
        ),
        weight: list[float] = typer.Option(
            None, "--weight", help="Mixture weight per --data.", show_default="1 each", callback=checks.weights
        ),
        out: Path = typer.Option(Path("checkpoints/pretrain"), "--out", help="Checkpoint folder to write."),
        preset: str = typer.Option(
            "cpu", "--preset", help="Policy size: tiny | cpu | paper | xr1-light.", callback=checks.policy_preset
        ),
        uvmc: str = typer.Option(
            "both",
            "--uvmc",
            help="Latent tokens: both | none | motion-only | vision-only.",
            callback=checks.policy_uvmc,
        ),
        expert_init: str = typer.Option(
            None,
            "--expert-init",
            metavar="stage1|random",
            help="The action expert's start: stage1 (the --codes motion decoder, as the paper) | random.",
            show_default="stage1 with --codes, else random",
            callback=checks.choice("--expert-init", ("stage1", "random")),
        ),
        state_noise: float = STATE_NOISE,
        image_shift: int = IMAGE_SHIFT,
        action_head: str = ACTION_HEAD,
        allow_inactive_codes: bool = ALLOW_INACTIVE,
        language_model: Path = LANGUAGE_MODEL,
        run: RunOptions = RunOptions(),
    ) -> None:
        from xr1cli.checkpoints import PRETRAIN
        from xr1cli.train.stage2 import pretrain_spec

        if run.resume:
            _report("stage 2", _resume(out, PRETRAIN, run))
            return
        spec_data = data_spec(data, weight)
        if codes is not None and not codes.exists():
            raise DataError(f"stage-1 checkpoint not found: {codes}")
        given = _given(state_noise=state_noise, image_shift=image_shift, action_head=action_head)
        cfg = _preset(preset, uvmc, language_model, given)
        spec = pretrain_spec(cfg, spec_data, str(codes.resolve()) if codes else None, allow_inactive_codes, expert_init)
        _report("stage 2", _train(spec, out, run))

    @app.command(help=FINETUNE_HELP, epilog=FINETUNE_EXAMPLES)
    @with_run_options
    def finetune(
        source: Path = typer.Option(
            None,
            "--from",
            help="Stage-2/3 checkpoint, or a stage-1 one (DT); required unless --resume.",
            callback=checks.checkpoint,
        ),
        data: list[Path] = typer.Option(
            None,
            "--data",
            help="Episode folder (repeatable); required unless --resume.",
            callback=checks.existing_folders,
        ),
        weight: list[float] = typer.Option(
            None, "--weight", help="Mixture weight per --data.", show_default="1 each", callback=checks.weights
        ),
        out: Path = typer.Option(Path("checkpoints/finetune"), "--out", help="Checkpoint folder to write."),
        keep_uvmc: bool = typer.Option(False, "--keep-uvmc", help="Keep L_uvmc (needs the stage-1 checkpoint)."),
        fresh_expert: bool = typer.Option(
            False,
            "--fresh-expert",
            help="Start the action expert from fresh weights, the rest from --from (a stage-2/3 checkpoint; "
            "docs/base-model.md).",
        ),
        freeze_stem: bool = typer.Option(
            False,
            "--freeze-stem",
            help="Keep the image stem (the convolutions) of --from (a stage-2/3 checkpoint) and run every frame "
            'through it once: faster steps (docs/policy.md, "Training speed").',
        ),
        preset: str = typer.Option(
            "cpu", "--preset", help="Policy size when --from is a stage-1 checkpoint.", callback=checks.policy_preset
        ),
        uvmc: str = typer.Option(
            "both", "--uvmc", help="Latent tokens when --from is a stage-1 checkpoint.", callback=checks.policy_uvmc
        ),
        state_noise: float = STATE_NOISE,
        image_shift: int = IMAGE_SHIFT,
        action_head: str = ACTION_HEAD,
        allow_inactive_codes: bool = ALLOW_INACTIVE,
        language_model: Path = LANGUAGE_MODEL,
        run: RunOptions = RunOptions(),
    ) -> None:
        from xr1cli.checkpoints import FINETUNE
        from xr1cli.train.stage2 import finetune_spec

        if run.resume:
            _report("stage 3", _resume(out, FINETUNE, run))
            return
        if source is None:
            raise UsageError("finetune needs --from CKPT (a stage-1, stage-2 or stage-3 checkpoint)")
        spec_data = data_spec(data, weight)
        given = _given(state_noise=state_noise, image_shift=image_shift, action_head=action_head)
        cfg = _preset(preset, uvmc, language_model, given)
        spec = finetune_spec(
            str(source.resolve()),
            spec_data,
            keep_uvmc,
            cfg,
            given,
            allow_inactive_codes,
            fresh_expert=fresh_expert,
            freeze_stem=freeze_stem,
        )
        _report("stage 3", _train(spec, out, run))
