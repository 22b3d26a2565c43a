"""The training options of learn-codes, pretrain and finetune are generated from TrainConfig and RunOptions."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from types import SimpleNamespace

import pytest
import typer
from typer.testing import CliRunner

from xr1cli.cli import main as cli_main
from xr1cli.cli.common import PRESET_DEFAULT, dataclass_options, shared_options
from xr1cli.cli.training_options import RunOptions
from xr1cli.optionfields import option, option_fields
from xr1cli.train.config import TrainConfig


def _command(name: str):
    cli_main._register()
    return typer.main.get_command(cli_main.app).commands[name]


@pytest.mark.parametrize("command", ["learn-codes", "pretrain", "finetune"])
def test_every_option_field_is_an_option_with_its_default_and_help(command):
    params = {p.name: p for p in _command(command).params}
    fields = option_fields(TrainConfig) + option_fields(RunOptions)
    assert {"steps", "warmup_steps", "num_workers", "resume", "stop_at"} <= {f.name for f in fields}
    for f in fields:
        p = params[f.name]
        shown = p.help.replace("\\[", "[")  # escaped "[steps]" for rich (xr1cli.cli.helptext)
        assert p.opts == ["--" + f.name.replace("_", "-")]
        assert p.default == (None if f.spec.from_preset else f.default), f.name
        assert shown == f.spec.help, f.name
        # one way to state a default: typer's "[default: ...]", the preset's where the preset decides
        assert p.show_default == (PRESET_DEFAULT if f.spec.from_preset else True), f.name
    # what is not an option field stays out: the loop's fixed settings, and RunOptions' container of the values
    assert not {"weight_decay", "betas", "grad_clip", "min_lr_ratio", "train"} & set(params)


@dataclass(frozen=True)
class _Toy:
    learning_rate: float = option(0.5, help="Step size.", check="positive")
    rounds: int = option(3, help="Rounds.", min=1)
    fixed: float = 1.0  # no option


def _run(cls: type, *args: str):
    seen = []

    def command(cfg: object = None) -> None:
        seen.append(cfg)

    app = typer.Typer()
    app.command()(shared_options("cfg", cls, dataclass_options(cls))(command))
    result = CliRunner().invoke(app, list(args))
    return result, seen


def test_options_follow_the_field_names_defaults_and_checks():
    result, seen = _run(_Toy, "--learning-rate", "0.25")
    assert result.exit_code == 0, result.output
    assert seen == [_Toy(learning_rate=0.25, rounds=3)]
    result, seen = _run(_Toy, "--rounds", "0")
    assert result.exit_code == 2 and not seen  # min=1
    result, seen = _run(_Toy, "--learning-rate", "-1")
    assert result.exit_code == 2 and "must be a finite number > 0" in result.output  # check="positive"
    assert _run(_Toy, "--fixed", "2")[0].exit_code == 2  # not an option

    # renaming a field renames its option
    renamed = dataclasses.make_dataclass(
        "Renamed", [("step_size", float, option(0.5, help="Step size.", check="positive"))], frozen=True
    )
    assert list(dataclass_options(renamed)) == ["step_size"]
    result, seen = _run(renamed, "--step-size", "2")
    assert result.exit_code == 0 and seen[0].step_size == 2.0
    assert _run(renamed, "--learning-rate", "2")[0].exit_code == 2


def test_a_run_takes_the_presets_steps_batch_and_lr_unless_given_and_caps_the_warmup():
    preset = SimpleNamespace(steps=300, batch_size=16, lr=3e-4)
    cfg = RunOptions(train={"steps": None, "batch_size": None, "lr": None, "seed": 4}).train_config(preset)
    assert (cfg.steps, cfg.batch_size, cfg.lr, cfg.seed) == (300, 16, 3e-4, 4)
    assert cfg.warmup_steps == 30  # the default 100, capped at a tenth of the steps
    cfg = RunOptions(train={"steps": 2000, "lr": 1e-3, "warmup_steps": 50}).train_config(preset)
    assert (cfg.steps, cfg.batch_size, cfg.lr, cfg.warmup_steps) == (2000, 16, 1e-3, 50)
