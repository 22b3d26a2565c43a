"""``xr1 codes encode``: the stage-1 codes of every window of a dataset, cached to one safetensors file.

The file holds, for the N windows of the dataset in its window order (episode by episode, then t):
``motion`` (N, 13, C) quantized motion codes and ``motion_index`` (N, 13); ``vision`` (N, K, 13, C) and
``vision_index`` (N, K, 13); ``camera_mask`` (N, K); ``has_actions`` (N,); ``episode`` (N,) and ``t`` (N,)
locating each window. Its metadata ``xr1`` (JSON) names the checkpoint, the data folder, the episode files and
the window config. Windows are normalized with the *checkpoint's* statistics, as in training. Stage 2 regresses
these continuous vectors (not the indices).
"""

from __future__ import annotations

import json
import logging
from dataclasses import asdict
from pathlib import Path
from typing import Any

import torch

from xr1cli.checkpoints import STAGE1, open_checkpoint
from xr1cli.errors import CheckpointError
from xr1cli.models.presets import Stage1Config
from xr1cli.models.quantizer import CodebookStatus, collapse_note

# read by the stage-2 targets too, so defined below both; imported from here by the training stack and tests
from xr1cli.models.stage1_io import default_codes_path, load_codes, load_stage1_model  # noqa: F401
from xr1cli.models.uvmc import UVMCModel
from xr1cli.train.checkpoint import save_weights

log = logging.getLogger(__name__)


def codebook_status(model_config: dict[str, Any], weights: dict[str, torch.Tensor]) -> CodebookStatus:
    """The codebook status of stage-1 weights (their ``steps_seen`` buffer) under their model config."""
    cfg = Stage1Config.from_dict(model_config)
    return CodebookStatus(cfg.quantizer.warmup_steps, int(weights["steps_seen"]))


def require_active_codebook(checkpoint: str | Path, allow_inactive: bool = False) -> CodebookStatus:
    """The status of a stage-1 checkpoint; CheckpointError if its codes were never quantized (unless allowed).

    Regressing the latents of a codebook the decoders never saw trains stage 2 towards nothing learned."""
    ck = open_checkpoint(checkpoint, STAGE1)
    status = codebook_status(ck.config["model"], ck.weights())
    if not status.active and not allow_inactive:
        raise CheckpointError(
            f"{checkpoint}: the stage-1 codebook was {status.describe()}; train it longer "
            f"(xr1 learn-codes --out {checkpoint} --resume --steps N) or pass --allow-inactive-codes"
        )
    cfg = ck.config["model"]
    note = collapse_warning(Path(checkpoint) / "metrics.jsonl", cfg["quantizer"]["entries"], cfg["n_codes"])
    note = "; ".join(filter(None, [note, checked_collapse(Path(checkpoint) / "code_check.json")]))
    if note:
        log.warning("%s: its codes %s; they are near-constant targets (docs/stage1.md, 'Collapse')", checkpoint, note)
    return status


def collapse_warning(metrics: Path, entries: int, n_codes: int) -> str:
    """The branches whose last logged batch of a stage-1 run collapsed (``quantizer.collapse_note``), or ""."""
    if not metrics.is_file():
        return ""
    last: dict[str, Any] = {}
    for line in metrics.read_text().splitlines():
        row = json.loads(line) if line.strip() else {}
        if any(k.endswith("_usage") for k in row):
            last = row
    notes = [
        f"{branch}: {note}"
        for branch in ("motion", "vision")
        if (note := collapse_note(last.get(f"{branch}_usage", 0.0), entries, n_codes))
    ]
    return "; ".join(notes)


def checked_collapse(path: Path) -> str:
    """The branches a finished run's per-position check (``code_check.json``) found collapsed, or ""."""
    if not path.is_file():
        return ""
    collapsed = json.loads(path.read_text()).get("collapsed", [])
    return f"{', '.join(collapsed)}: COLLAPSED per code position (code_check.json)" if collapsed else ""


def window_dataset(ck: Any, data_dir: str | Path) -> Any:
    """The :class:`WindowDataset` of ``data_dir`` with the checkpoint's window config and statistics."""
    from xr1cli.data.run_window import read_window
    from xr1cli.data.stats import DatasetStats
    from xr1cli.data.windows import WindowDataset

    stats = DatasetStats.from_json(ck.stats) if ck.stats else None
    return WindowDataset(data_dir, read_window(ck.config), stats=stats)


def encode_windows(model: UVMCModel, ds: Any, batch_size: int = 32) -> dict[str, torch.Tensor]:
    """The tensors of a codes file (module docstring) for every window of ``ds``, in its order."""
    from xr1cli.data.windows import collate_windows

    loader = torch.utils.data.DataLoader(ds, batch_size=batch_size, shuffle=False, collate_fn=collate_windows)
    parts: dict[str, list[torch.Tensor]] = {}
    for batch in loader:
        codes = model.encode(batch)
        codes["camera_mask"], codes["has_actions"] = batch["camera_mask"], batch["has_actions"]
        for k, v in codes.items():
            parts.setdefault(k, []).append(v)
    tensors = {k: torch.cat(v) for k, v in parts.items()}
    samples = torch.as_tensor(ds.samples, dtype=torch.int64)
    tensors["episode"], tensors["t"] = samples[:, 0].contiguous(), samples[:, 1].contiguous()
    return tensors


def _codes_meta(ck: Any, data_dir: str | Path, ds: Any) -> dict[str, Any]:
    return {
        "checkpoint": str(Path(ck.path).resolve()),
        "data": str(Path(data_dir).resolve()),
        "episodes": [str(e.info.path) for e in ds.episodes],
        "window": asdict(ds.config),
        "windows": len(ds),
        "codebook": ck.config["model"]["quantizer"],
    }


def encode_dataset(
    checkpoint: str | Path, data_dir: str | Path, out: str | Path | None = None, batch_size: int = 32
) -> tuple[Path, int]:
    """Encode every window of ``data_dir``; returns (file written, number of windows)."""
    model, ck = load_stage1_model(checkpoint)
    ds = window_dataset(ck, data_dir)
    tensors = encode_windows(model, ds, batch_size)
    path = Path(out) if out is not None else default_codes_path(checkpoint, data_dir)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_weights(path, tensors, {"xr1": json.dumps(_codes_meta(ck, data_dir, ds))})
    return path, len(ds)


def cached_codes(
    model: UVMCModel, ck: Any, data_dir: str | Path, ds: Any, batch_size: int = 32, refresh: bool = False
) -> tuple[dict[str, torch.Tensor], bool]:
    """(codes of every window of ``ds``, whether they came from the cache).

    The default codes file of ``data_dir`` is used when it describes the same episodes and window config and is
    newer than the weights; otherwise the windows are encoded and the file (re)written.
    """
    path = default_codes_path(ck.path, data_dir)
    meta = _codes_meta(ck, data_dir, ds)
    if not refresh and path.is_file() and path.stat().st_mtime_ns >= (ck.path / "model.safetensors").stat().st_mtime_ns:
        tensors, old = load_codes(path)
        window = {**old.get("window", {}), "image_size": tuple(old.get("window", {}).get("image_size", ()))}
        same = old.get("episodes") == meta["episodes"] and old.get("windows") == len(ds)
        if same and window == {**meta["window"], "image_size": tuple(meta["window"]["image_size"])}:
            return tensors, True
    tensors = encode_windows(model, ds, batch_size)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_weights(path, tensors, {"xr1": json.dumps(meta)})
    return tensors, False
