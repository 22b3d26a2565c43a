"""Reading a checkpoint folder (format: ``docs/checkpoints.md``): what every command that loads one uses.

Inference (``xr1cli/policy.py``) loads checkpoints through this module alone, so it never imports the training
stack; writing and resuming a run live in ``xr1cli/train/checkpoint.py``.
"""

from __future__ import annotations

import contextlib
import json
import pickle
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file

from xr1cli.errors import CheckpointError

FORMAT = "xr1-checkpoint"
VERSION = 1

# config.json's "stage": what trained the folder.
STAGE1 = "stage1"  # xr1 learn-codes: the UVMC model
PRETRAIN = "stage2"  # xr1 pretrain: the policy
FINETUNE = "stage3"  # xr1 finetune: the policy, post-trained
POLICY_STAGES = (PRETRAIN, FINETUNE)

# What a damaged checkpoint raises while it is read and turned into a model: each becomes one CheckpointError line.
_LOAD_ERRORS = (
    SafetensorError,
    pickle.UnpicklingError,
    EOFError,
    json.JSONDecodeError,
    UnicodeDecodeError,
    KeyError,
    IndexError,
    TypeError,
    ValueError,
    AttributeError,
    RuntimeError,  # torch: size mismatches, a truncated zip
    OSError,
)


@contextlib.contextmanager
def loading(path: str | Path, what: str = "checkpoint") -> Iterator[None]:
    """Turn the errors of reading a damaged checkpoint (and building a model from it) into one CheckpointError
    naming the folder: its files are data, and data that does not fit is a user's problem, not a bug."""
    try:
        yield
    except CheckpointError:
        raise
    except _LOAD_ERRORS as e:
        detail = str(e).strip().splitlines()[0][:200] if str(e).strip() else ""
        raise CheckpointError(
            f"{path}: the {what} is damaged or incompatible ({type(e).__name__}{': ' + detail if detail else ''})"
        ) from None


def load_weights(path: Path) -> dict[str, torch.Tensor]:
    """A safetensors file (loading weights never runs code from the file); CheckpointError if it is damaged."""
    with loading(path.parent, f"weights file {path.name}"):
        return load_file(str(path))


@dataclass(frozen=True)
class Checkpoint:
    """A loaded checkpoint folder."""

    path: Path
    config: dict[str, Any]
    stats: dict[str, Any]

    @property
    def stage(self) -> str:
        return self.config["stage"]

    def weights(self) -> dict[str, torch.Tensor]:
        """The weights (safetensors: no code runs); CheckpointError if the file is damaged."""
        return load_weights(self.path / "model.safetensors")


def open_checkpoint(path: str | Path, stage: str | None = None) -> Checkpoint:
    """Open a checkpoint folder, checking it is complete (and of ``stage`` if given)."""
    p = Path(path)
    if not p.is_dir():
        raise CheckpointError(f"checkpoint folder not found: {p}")
    cfg_path = p / "config.json"
    if not cfg_path.is_file():
        raise CheckpointError(f"{p} is not an xr1 checkpoint (no config.json)")
    try:
        config = json.loads(cfg_path.read_text())
    except json.JSONDecodeError as e:
        raise CheckpointError(f"{cfg_path} is not valid JSON ({e.msg} at line {e.lineno})") from None
    except UnicodeDecodeError:
        raise CheckpointError(f"{cfg_path} is not text (UTF-8 JSON)") from None
    if not isinstance(config, dict) or config.get("format") != FORMAT:
        raise CheckpointError(f"{p} is not an xr1 checkpoint (config.json has no format '{FORMAT}')")
    if not isinstance(config.get("stage"), str) or not isinstance(config.get("model", {}), dict):
        raise CheckpointError(f"{cfg_path} is damaged: it needs a 'stage' name (and 'model' is a table)")
    if stage is not None and config.get("stage") != stage:
        raise CheckpointError(f"{p} is a {config.get('stage')} checkpoint, not a {stage} one")
    if not (p / "model.safetensors").is_file():
        raise CheckpointError(f"{p} has no model.safetensors yet (training has not saved a step)")
    stats_path = p / "stats.json"
    with loading(p, "stats.json"):
        stats = json.loads(stats_path.read_text()) if stats_path.is_file() else {}
        if not isinstance(stats, dict):
            raise ValueError("stats.json is not a JSON object")
    return Checkpoint(p, config, stats)
