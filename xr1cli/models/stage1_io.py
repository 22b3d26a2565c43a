"""A stage-1 checkpoint as its readers need it: the frozen model and its code caches.

Training (``xr1 codes encode``, ``xr1 codes analyse``) and the stage-2 targets
(:mod:`xr1cli.models.policy.targets`) both read them, so they live here, below both. Writing a cache is
:mod:`xr1cli.train.codes`.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import torch
from safetensors import safe_open
from safetensors.torch import load_file

from xr1cli.checkpoints import STAGE1, open_checkpoint
from xr1cli.models.presets import Stage1Config
from xr1cli.models.uvmc import UVMCModel


def load_stage1_model(checkpoint: str | Path) -> tuple[UVMCModel, Any]:
    """(model in eval mode, Checkpoint) of a stage-1 checkpoint folder."""
    ck = open_checkpoint(checkpoint, STAGE1)
    model = UVMCModel(Stage1Config.from_dict(ck.config["model"]))
    model.load_state_dict(ck.weights())
    return model.eval(), ck


def default_codes_path(checkpoint: str | Path, data_dir: str | Path) -> Path:
    """``CHECKPOINT/codes/<folder name>-<8 hex of its resolved path>.safetensors``: the hash keeps folders of the same
    name apart (every demo's data is called ``episodes``), which would otherwise overwrite each other's codes."""
    root = Path(data_dir).resolve()
    return Path(checkpoint) / "codes" / f"{root.name}-{hashlib.sha1(str(root).encode()).hexdigest()[:8]}.safetensors"


def load_codes(path: str | Path) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    """(tensors, metadata) of a codes file written by :func:`xr1cli.train.codes.encode_dataset`."""
    with safe_open(str(path), "pt") as f:
        meta = json.loads((f.metadata() or {}).get("xr1", "{}"))
    return load_file(str(path)), meta
