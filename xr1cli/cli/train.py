"""`xr1 learn-codes` (stage 1), `xr1 codes encode` and `xr1 codes analyse`; `pretrain` / `finetune` live in ``policy_train``."""

from __future__ import annotations

import json
from pathlib import Path

import typer
from rich.table import Table

from xr1cli.cli import checks
from xr1cli.cli.common import PRESET_DEFAULT, console, group
from xr1cli.cli.helptext import examples
from xr1cli.cli.training_options import RunOptions, data_spec, with_run_options
from xr1cli.errors import DataError

LEARN_HELP = """Stage 1: learn Unified Vision-Motion Codes with the dual-branch VQ-VAE.

Trains on episode folders (--data, repeatable, mixed with --weight) into a checkpoint folder (--out). The same
command runs under `torchrun --nproc-per-node N`. The alignment's posterior is the softmax over each code's
channels (`channel`, as in the reference implementation) or of the negative squared distances to the codebook
entries (`distance`).
"""

LEARN_EXAMPLES = examples(
    (
        "Stage 1 on one folder of demonstrations",
        "xr1 learn-codes --data demos --out runs/codes --steps 2000",
    ),
    (
        "A mixture of two robots' data, the first weighted twice",
        "xr1 learn-codes --data demos-ur5e --data demos-franka --weight 2 --weight 1 --out runs/codes",
    ),
    ("Continue an interrupted run where its last snapshot left it", "xr1 learn-codes --resume --out runs/codes"),
)


def register(app: typer.Typer) -> None:
    @app.command("learn-codes", help=LEARN_HELP, epilog=LEARN_EXAMPLES)
    @with_run_options
    def learn_codes(
        data: list[Path] = typer.Option(
            None,
            "--data",
            help="Episode folder (repeat for a mixture); required unless --resume.",
            callback=checks.existing_folders,
        ),
        weight: list[float] = typer.Option(
            None, "--weight", help="Mixture weight per --data.", show_default="1 each", callback=checks.weights
        ),
        out: Path = typer.Option(Path("checkpoints/codes"), "--out", help="Checkpoint folder to write."),
        preset: str = typer.Option(
            "cpu", "--preset", help="Model size: tiny | cpu | paper | xr1-light.", callback=checks.stage1_preset
        ),
        uvmc: str = typer.Option(
            "both", "--uvmc", help="Codes to learn: both | motion-only | vision-only.", callback=checks.uvmc
        ),
        no_align: bool = typer.Option(False, "--no-align", help="Drop the alignment loss."),
        align_posterior: str = typer.Option(
            None,
            "--align-posterior",
            help="distance (soft assignment to the codebook entries, on the encoder outputs) | channel (softmax "
            "over the channels of the quantized codes, as the reference code) | contrastive (each motion code "
            "against the batch's vision codes, InfoNCE; not in the paper).",
            show_default=PRESET_DEFAULT,
            callback=checks.align_posterior,
        ),
        align_weight: float = typer.Option(
            None, "--align-weight", min=0.0, help="Weight of L_align in the total loss.", show_default=PRESET_DEFAULT
        ),
        align_reduce: str = typer.Option(
            None,
            "--align-reduce",
            help="L_align over a sample's code positions: mean | sum (the reference).",
            show_default=PRESET_DEFAULT,
            callback=checks.choice("--align-reduce", ("mean", "sum")),
        ),
        align_temperature: float = typer.Option(
            None,
            "--align-temperature",
            callback=checks.positive,
            help="The distance posterior's temperature (per channel of squared distance) or the contrastive "
            "term's (of the cosine; 0.1 is usual).",
            show_default=PRESET_DEFAULT,
        ),
        align_gradient: str = typer.Option(
            None,
            "--align-gradient",
            help="Branches the alignment trains: vision (tiny, cpu) | both (paper, xr1-light; as the paper).",
            show_default=PRESET_DEFAULT,
            callback=checks.choice("--align-gradient", ("vision", "both")),
        ),
        codebook: str = typer.Option(
            "shared", "--codebook", help="shared | separate (one per branch).", callback=checks.codebook
        ),
        codebook_size: int = typer.Option(
            None, "--codebook-size", min=2, help="Codebook entries.", show_default=PRESET_DEFAULT
        ),
        code_dim: int = typer.Option(
            None, "--code-dim", min=1, help="Code (codebook entry) dimension.", show_default=PRESET_DEFAULT
        ),
        reseed_dead: bool = typer.Option(False, "--reseed-dead-codes", help="Re-seed unused codebook entries."),
        codebook_warmup: int = typer.Option(
            None,
            "--codebook-warmup",
            min=0,
            show_default=PRESET_DEFAULT,
            help="Steps the quantizer passes its input through before the codebook is seeded (small presets; at "
            "most a tenth of --steps). At least --steps: codes are never quantized.",
        ),
        pretrained_vision: Path = typer.Option(
            None, "--pretrained-vision", help="Local safetensors for the image encoder."
        ),
        context_drop: float = typer.Option(
            None,
            "--context-drop",
            min=0.0,
            max=1.0,
            show_default=PRESET_DEFAULT,
            help="Fraction of o_t's patches the vision decoder does not see in training (what moves must come "
            "from the codes).",
        ),
        vq_beta: float = typer.Option(
            None,
            "--vq-beta",
            min=0.0,
            show_default=PRESET_DEFAULT,
            help="Beta of both VQ terms (codebook and commitment) on both branches; the paper's is 0.25.",
        ),
        vision_beta: float = typer.Option(
            None,
            "--vision-beta",
            min=0.0,
            show_default="--vq-beta",
            help="Beta of the vision branch's codebook and commitment terms.",
        ),
        vision_usage_weight: float = typer.Option(
            None,
            "--vision-usage-weight",
            min=0.0,
            show_default=PRESET_DEFAULT,
            help="Weight of the per-position usage term on the vision codes (mutual information of input and entry).",
        ),
        run: RunOptions = RunOptions(),
    ) -> None:
        from xr1cli.models.presets import get_preset, with_overrides
        from xr1cli.train.stage1 import learn_codes as train

        progress = not run.no_progress
        if run.resume:
            result = train(None, None, None, out, resume=True, steps=run.steps, progress=progress, stop_at=run.stop_at)
        else:
            spec = data_spec(data, weight, "learn-codes")
            cfg = with_overrides(
                get_preset(preset),
                uvmc=uvmc,
                codebook=codebook,
                codebook_size=codebook_size,
                code_dim=code_dim,
                align=not no_align,
                align_posterior=align_posterior,
                align_weight=align_weight,
                align_reduce=align_reduce,
                align_temperature=align_temperature,
                align_detach_motion=None if align_gradient is None else align_gradient == "vision",
                codebook_warmup=codebook_warmup,
                reseed_dead=reseed_dead,
                batch_size=run.train["batch_size"],
                steps=run.steps,
                pretrained_vision=str(pretrained_vision) if pretrained_vision else None,
                context_drop=context_drop,
                beta=vq_beta,
                vision_beta=vision_beta,
                vision_usage_weight=vision_usage_weight,
            )
            result = train(cfg, run.train_config(cfg), spec, out, progress=progress, stop_at=run.stop_at)
        m = result.last_metrics
        shown = ", ".join(f"{k} {m[k]:.4g}" for k in ("loss", "motion_flow", "vision_recon") if k in m)
        console.print(f"stage 1: step {result.step} -> {result.out}" + (f" ({shown})" if shown else ""))

    codes = group("Stage-1 codes of a dataset.")

    @codes.command(
        help="Encode every window of a dataset with a stage-1 checkpoint (stage-2 targets).",
        epilog=examples(
            (
                "The codes of a dataset, cached in the checkpoint folder",
                "xr1 codes encode --checkpoint runs/codes --data demos",
            )
        ),
    )
    def encode(
        checkpoint: Path = typer.Option(..., "--checkpoint", help="A stage-1 checkpoint folder."),
        data: Path = typer.Option(..., "--data", help="Episode folder."),
        out: Path = typer.Option(
            None, "--out", help="File to write.", show_default="CHECKPOINT/codes/DATA-HASH.safetensors"
        ),
        batch_size: int = typer.Option(32, "--batch-size", min=1, help="Windows per forward pass."),
    ) -> None:
        from xr1cli.train.codes import encode_dataset

        if not data.exists():
            raise DataError(f"data folder not found: {data}")
        path, n = encode_dataset(checkpoint, data, out, batch_size)
        console.print(f"{n} windows -> {path}")

    @codes.command(
        "analyse",
        help="Nearest-neighbour statistics of the codes on phase-labelled episodes (paper Table 12); JSON with --out.",
        epilog=examples(
            (
                "How well the codes of phase-labelled episodes match across tasks",
                "xr1 codes analyse --checkpoint runs/codes --data demos-phases --out nn.json",
            )
        ),
    )
    def analyse(
        checkpoint: Path = typer.Option(..., "--checkpoint", help="A stage-1 checkpoint folder."),
        data: list[Path] = typer.Option(..., "--data", help="Episode folder with /phase labels (repeatable)."),
        out: Path = typer.Option(None, "--out", help="Write the full report as JSON here."),
        camera_slot: int = typer.Option(0, "--camera-slot", min=0, help="Camera slot of the vision codes."),
        batch_size: int = typer.Option(32, "--batch-size", min=1, help="Windows per forward pass."),
        refresh: bool = typer.Option(False, "--refresh", help="Re-encode even where cached codes are current."),
    ) -> None:
        from xr1cli.train.code_analysis import analyse_codes

        for d in data:
            if not d.exists():
                raise DataError(f"data folder not found: {d}")
        report = analyse_codes(checkpoint, data, camera_slot, batch_size, refresh)
        for table in _report_tables(report):
            console.print(table)
        console.print(f"codebook {report['codebook_active']['description']}", highlight=False)
        for branch, u in report["codes"].items():
            console.print(
                f"{branch} codes: {u['usage']:.0%} of {report['codebook_entries']} entries used, perplexity "
                f"{u['perplexity']:.1f}, {u['distinct_sequences']} distinct code sequences",
                highlight=False,
            )
        for line in report["code_check_lines"]:
            console.print(line, highlight=False)
        for note in report["notes"]:
            console.print(f"note: {note}", highlight=False)
        if out is not None:
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_text(json.dumps(report, indent=2) + "\n")
            console.print(f"report -> {out}", highlight=False)

    app.add_typer(codes, name="codes")


def _report_tables(report: dict) -> list[Table]:
    """Per task and overall: nearest-neighbour hit rates with their chance levels; then the Table-12 similarities."""
    cams = ", ".join(sorted(set(report["cameras"].values()))) or "-"
    ret, raw = report["retrieval"], report["raw_actions"]
    rows = [(name, r, raw["per_task"][name]) for name, r in ret["per_task"].items()]
    rows.append(("overall", ret["overall"], raw["overall"]))
    kinds = ("motion_same_{}", "vision_matches_motion_{}", "vision_same_{}")
    same = Table(
        title=f"nearest neighbour (other episodes) of the same task & phase: {report['windows']} windows, "
        f"{report['episodes']} episodes, vision codes of {cams}"
    )
    loose = Table(title="... of the same phase name (any task), and of the same task")
    for col in ("task", "windows", "chance", "MC->MC", "MC->VC", "VC->VC", "raw actions"):
        same.add_column(col, justify="left" if col == "task" else "right")
    for col in ("task", "phase chance", "MC->MC", "MC->VC", "VC->VC", "raw actions", "task chance", "MC->MC task"):
        loose.add_column(col, justify="left" if col == "task" else "right")
    for name, r, a in rows:
        last = name == rows[-2][0]
        labels = [_num(r[k]) for k in ("motion_same_label", "vision_matches_motion", "vision_same_label")]
        same.add_row(name, str(r["n"]), _num(r["chance"]), *labels, _num(a["motion_same_label"]), end_section=last)
        phases = [_num(r[k.format("phase")]) for k in kinds]
        task_cells = [_num(r["task_chance"]), _num(r["motion_same_task"])]
        loose.add_row(
            name, _num(r["phase_chance"]), *phases, _num(a["motion_same_phase"]), *task_cells, end_section=last
        )
    tables = [same, loose]
    if report["table12"] is not None:
        t12 = Table(title="Table 12, episode to episode: mode / mean of (max_i cos(MC_i, VC_j) + 1) / 2")
        for col in ("source task", "SE.ST. (same task)", "SE.DT. (other tasks)"):
            t12.add_column(col, justify="left" if col == "source task" else "right")
        for name, s in report["table12"]["per_task"].items():
            t12.add_row(name, _pair(s, "se_st"), _pair(s, "se_dt"))
        tables.append(t12)
    return tables


def _num(value: float | None) -> str:
    return "-" if value is None else f"{value:.3f}"


def _pair(s: dict, key: str) -> str:
    mode, mean = s[f"{key}_mode"], s[f"{key}_mean"]
    return "-" if mode is None else f"{mode:.2f} / {mean:.2f}"
