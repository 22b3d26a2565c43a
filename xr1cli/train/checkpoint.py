"""Writing checkpoint folders and resuming runs (format: ``docs/checkpoints.md``; reading: ``xr1cli/checkpoints.py``).

::

    RUN/config.json         complete: stage, model config, train config, data config, robots   (written once)
    RUN/model.safetensors   the latest weights (never pickle)
    RUN/stats.json          normalization statistics copied from the data
    RUN/metrics.jsonl       one JSON object per logged step
    RUN/summary.md          short human-readable summary
    RUN/training_state/     what --resume needs: model.safetensors (hard link), state.pt (optimizer, scheduler,
                            RNG states; tensors and plain Python only, loaded with weights_only=True), state.json

Crash safety: a snapshot is written in full to ``RUN/.training_state.tmp`` and then swapped in with two
directory renames; a crash between them leaves ``RUN/.training_state.old``, which :func:`training_state_dir`
recovers. ``model.safetensors`` is replaced by an atomic rename. So kill -9 at any instant leaves the last good
snapshot readable.

A write that fails (disk full, permission denied, read-only folder, a file in the way) raises one
:class:`~xr1cli.errors.StorageError` line naming the operation, the path and what is kept; the temporary files
and ``.training_state.tmp`` are removed, and the previous snapshot stays resumable.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError
from safetensors.torch import save_file

from xr1cli.checkpoints import load_weights, loading
from xr1cli.errors import CheckpointError, storage_error, writing

STATE_DIR = "training_state"


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _remove(path: Path) -> None:
    """Best-effort removal of a temporary file or folder after a failed write (the write's error is the news)."""
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        with contextlib.suppress(OSError):
            path.unlink(missing_ok=True)


def _write_file(path: Path, data: bytes | str) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        with open(tmp, "wb") as f:
            f.write(data.encode() if isinstance(data, str) else data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        _remove(tmp)
        raise


def _save_safetensors(path: Path, state: dict[str, torch.Tensor], metadata: dict[str, str] | None) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        save_file({k: v.detach().contiguous().cpu() for k, v in state.items()}, str(tmp), metadata=metadata)
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        _remove(tmp)
        raise


def write_atomic(path: Path, data: bytes | str) -> None:
    """Write a file via tmp + fsync + rename: readers see the old or the new file, never half of one.

    Raises:
        StorageError: the file could not be written (the old one, if any, is kept).
    """
    with writing("writing", path, "its previous version, if any, is kept" if path.exists() else ""):
        _write_file(path, data)


def write_json(path: Path, obj: Any) -> None:
    write_atomic(path, json.dumps(obj, indent=2, sort_keys=True) + "\n")


def append_jsonl(path: Path, obj: Any) -> None:
    """Append one JSON object as a line (``metrics.jsonl``); StorageError if it cannot be written."""
    with writing("appending to", path, "the lines written before are kept"), open(path, "a") as f:
        f.write(json.dumps(obj) + "\n")
        f.flush()


def save_weights(path: Path, state: dict[str, torch.Tensor], metadata: dict[str, str] | None = None) -> None:
    """safetensors, written atomically.

    Raises:
        StorageError: the file could not be written (the old one, if any, is kept; no temporary file is left).
    """
    try:
        _save_safetensors(path, state, metadata)
    except (OSError, SafetensorError) as e:
        kept = "its previous version is kept" if path.exists() else ""
        raise storage_error(e, "writing", path, kept) from None


def training_state_dir(run: Path) -> Path | None:
    """The last complete training state of a run, recovering from a crash mid-swap; None if there is none."""
    cur, old = run / STATE_DIR, run / f".{STATE_DIR}.old"
    if (cur / "state.json").is_file():
        return cur
    if (old / "state.json").is_file():
        os.replace(old, cur)  # the crash came between the two renames: the old snapshot is the good one
        return cur
    return None


def snapshot_step(run: Path) -> int | None:
    """The step of the run's last complete snapshot; None if it has none."""
    d = training_state_dir(run)
    if d is None:
        return None
    try:
        return int(json.loads((d / "state.json").read_text())["step"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def has_snapshot(run: Path) -> bool:
    """Whether ``run`` holds something worth keeping: a training snapshot or weights (an exported checkpoint)."""
    return training_state_dir(run) is not None or (run / "model.safetensors").exists()


# What a run writes before its first snapshot (and the temporary files of those writes).
UNSAVED_RUN_FILES = ("config.json", "stats.json", "metrics.jsonl", "summary.md", "tensorboard", f".{STATE_DIR}.tmp")


def remove_unsaved_run(run: Path) -> None:
    """Remove what a run that never saved a snapshot wrote, and the folder if that leaves it empty.

    Such a run cannot be resumed; removing it lets the same command start over instead of refusing the folder.
    Files the run did not write are left alone.
    """
    for name in UNSAVED_RUN_FILES:
        _remove(run / name)
        _remove(run / f".{name}.tmp")
    with contextlib.suppress(OSError):
        run.rmdir()  # only when empty


def save_training_state(
    run: Path,
    model_state: dict[str, torch.Tensor],
    state: dict[str, Any],
    info: dict[str, Any],
) -> None:
    """Write a complete snapshot, then swap it in; also refresh ``RUN/model.safetensors``.

    Raises:
        StorageError: the snapshot could not be written; ``.training_state.tmp`` is removed and the previous
            snapshot (if any) is what ``--resume`` continues from.
    """
    try:
        _save_training_state(run, model_state, state, info)
    except (OSError, SafetensorError) as e:
        for leftover in (run / f".{STATE_DIR}.tmp", run / ".model.safetensors.link"):
            _remove(leftover)
        d = training_state_dir(run)  # also puts a snapshot half-way through the swap back in place
        try:
            step = json.loads((d / "state.json").read_text())["step"] if d is not None else None
        except (OSError, ValueError, KeyError):
            step = "?"
        if d is None:
            kept = "no earlier snapshot to resume from"
        elif step == info["step"]:
            kept = f"the snapshot of step {step} is complete; only {run / 'model.safetensors'} may be older"
        else:
            kept = f"the previous snapshot (step {step}) is kept: --resume continues from it"
        raise storage_error(e, f"saving the training state (step {info['step']}) to", run, kept) from None


def _save_training_state(
    run: Path,
    model_state: dict[str, torch.Tensor],
    state: dict[str, Any],
    info: dict[str, Any],
) -> None:
    tmp, cur, old = run / f".{STATE_DIR}.tmp", run / STATE_DIR, run / f".{STATE_DIR}.old"
    if tmp.exists():
        shutil.rmtree(tmp)  # a crash during an earlier write: never complete, never used
    tmp.mkdir(parents=True)
    _save_safetensors(tmp / "model.safetensors", model_state, {"step": str(info["step"])})
    buf = io.BytesIO()
    torch.save(state, buf)  # in memory: torch's own file writer reports a full disk as a bare RuntimeError
    with open(tmp / "state.pt", "wb") as f:
        f.write(buf.getbuffer())
        f.flush()
        os.fsync(f.fileno())
    _write_file(tmp / "state.json", json.dumps(info, indent=2, sort_keys=True) + "\n")  # last: marks it complete
    _fsync_dir(tmp)
    if cur.exists():
        if old.exists():
            shutil.rmtree(old)
        os.replace(cur, old)
    os.replace(tmp, cur)
    _fsync_dir(run)
    if old.exists():
        shutil.rmtree(old)
    link = run / ".model.safetensors.link"
    if link.exists():
        link.unlink()
    try:
        os.link(cur / "model.safetensors", link)  # no second copy on disk
    except OSError:
        shutil.copyfile(cur / "model.safetensors", link)
    os.replace(link, run / "model.safetensors")


def load_training_state(run: Path) -> tuple[dict[str, torch.Tensor], dict[str, Any], dict[str, Any]]:
    """(model state, optimizer/scheduler/RNG state, info) of the last snapshot.

    ``state.pt`` is loaded with ``weights_only=True``: tensors and plain Python only, a pickle that would run code
    is refused. Raises CheckpointError (one line) for a snapshot that cannot be read.
    """
    d = training_state_dir(run)
    if d is None:
        raise CheckpointError(
            f"no training state to resume in {run} (nothing was saved yet): run the command again without --resume"
            " to start over"
        )
    with loading(d, "training state"):
        state = torch.load(d / "state.pt", map_location="cpu", weights_only=True)
        info = json.loads((d / "state.json").read_text())
        if not isinstance(state, dict) or not isinstance(info, dict) or not isinstance(info.get("step"), int):
            raise ValueError("state.pt or state.json does not hold what a snapshot holds")
        return load_weights(d / "model.safetensors"), state, info


WEIGHT_FILES = ("config.json", "model.safetensors", "stats.json", "summary.md", "metrics.jsonl")


def export_weights(run: Path, dest: Path, stage1: str | None = None) -> Path:
    """A deployable copy of the run folder ``run`` as it is now: weights, config, stats and logs, no training state
    (what a shipped model or a learning curve's intermediate checkpoint needs; ``--resume`` cannot continue it).

    ``stage1``: where the copy's stage-1 checkpoint is, relative to ``dest`` (a shipped model names the codes shipped
    beside it, e.g. ``../xr1-sim-codes``, instead of the training machine's path)."""
    dest.mkdir(parents=True, exist_ok=True)
    for name in WEIGHT_FILES:
        if (run / name).exists():
            shutil.copy2(run / name, dest / name)
    if stage1 is not None:
        config = json.loads((dest / "config.json").read_text())
        config["stage1"] = stage1
        write_json(dest / "config.json", config)
    return dest


KEPT_DIR = "steps"  # --keep-every: RUN/steps/STEP, each a deployable checkpoint


def keep_step(run: Path, step: int) -> Path:
    """Copy the run as just saved at ``step`` to ``RUN/steps/STEP`` (six digits, so listings sort by step)."""
    dest = run / KEPT_DIR / f"{step:06d}"
    with writing(f"keeping the weights of step {step} in", dest, "the run itself is saved"):
        return export_weights(run, dest)


def drop_kept_after(run: Path, step: int) -> None:
    """Remove kept steps after ``step``: a resume from that snapshot writes them again."""
    kept = run / KEPT_DIR
    for d in kept.iterdir() if kept.is_dir() else ():
        if d.name.isdigit() and int(d.name) > step:
            shutil.rmtree(d)
