"""``xr1 codes analyse``: the nearest-neighbour statistics (paper Table 12) of a stage-1 checkpoint's codes on
phase-labelled episodes (docs/stage1.md). Encoding and caching are :mod:`xr1cli.train.codes`."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch

from xr1cli.train.codes import cached_codes, load_stage1_model, window_dataset


def analyse_codes(
    checkpoint: str | Path,
    data_dirs: list[str | Path] | list[Path],
    camera_slot: int = 0,
    batch_size: int = 32,
    refresh: bool = False,
) -> dict[str, Any]:
    """The nearest-neighbour statistics (paper Table 12) of a stage-1 checkpoint on phase-labelled episodes.

    Windows are labelled (episode task, ``/phase`` at the window's first frame); episodes without phase labels and
    human video are left out. Codes come from the cache where it is current (:func:`cached_codes`). Every
    retrieval skips the window's own episode. Returns a JSON-ready report (see ``docs/stage1.md``).

    Raises:
        DataError: no phase-labelled episode in the data.
        UsageError: ``camera_slot`` outside the window config's camera slots.
    """
    from xr1cli.errors import DataError, UsageError
    from xr1cli.models.analysis import neighbour_hits, task_pairs
    from xr1cli.models.code_usage import code_check
    from xr1cli.models.quantizer import code_statistics

    model, ck = load_stage1_model(checkpoint)
    cfg = model.cfg
    keys = ("motion", "vision", "motion_index", "vision_index", "episode", "actions")
    parts: dict[str, list] = {k: [] for k in keys}
    tasks: list[str] = []
    phases: list[str] = []
    cameras: dict[str, str] = {}
    skipped, cached, n_eps = 0, [], 0
    for data_dir in data_dirs:
        ds = window_dataset(ck, data_dir)
        if not 0 <= camera_slot < ds.config.max_cameras:
            raise UsageError(f"--camera-slot {camera_slot} is outside 0..{ds.config.max_cameras - 1}")
        labelled = np.array([bool(e.phases) for e in ds.episodes])
        skipped += int((~labelled).sum())
        if not labelled.any():
            continue
        codes, hit = cached_codes(model, ck, data_dir, ds, batch_size, refresh)
        cached.append(hit)
        task, phase = ds.labels()
        keep = labelled[ds.samples[:, 0]] & codes["has_actions"].numpy()
        if cfg.has_vision:
            keep &= codes["camera_mask"][:, camera_slot].numpy()
        for emb, slots in ds.slots.items():
            if camera_slot < len(slots):
                cameras[emb] = slots[camera_slot][0]
        rows = torch.from_numpy(np.flatnonzero(keep))
        if cfg.has_motion:
            parts["motion"].append(codes["motion"][rows])
            parts["motion_index"].append(codes["motion_index"][rows])
        if cfg.has_vision:
            parts["vision"].append(codes["vision"][rows, camera_slot])
            parts["vision_index"].append(codes["vision_index"][rows, camera_slot])
        parts["episode"].append(torch.as_tensor(ds.samples[keep, 0] + n_eps))
        parts["actions"].append(_action_chunks(ds, ds.samples[keep]))
        tasks += [task[i] for i in rows.tolist()]
        phases += [phase[i] for i in rows.tolist()]
        n_eps += len(ds.episodes)
    if not tasks:
        where = ", ".join(str(d) for d in data_dirs)
        raise DataError(
            f"{where}: no phase-labelled episodes (record them with `xr1 record --teleop scripted`; "
            f"{skipped} episode(s) without /phase)"
        )
    t = {k: torch.cat(v) for k, v in parts.items() if v and k != "actions"}
    motion, vision = t.get("motion"), t.get("vision")
    episode = t["episode"].numpy()
    task_arr = np.asarray(tasks)
    hits = neighbour_hits(motion, vision, tasks, phases, episode)
    per_task = {name: hits.summary(task_arr == name).to_dict() for name in sorted(set(tasks))}
    # The same retrieval on the normalized action chunks themselves: what the codes are to be compared with.
    width = max(a.shape[-1] for a in parts["actions"])
    chunks = torch.cat([torch.nn.functional.pad(a, (0, width - a.shape[-1])) for a in parts["actions"]])
    raw = neighbour_hits(chunks, None, tasks, phases, episode)
    usage: dict[str, dict[str, float | int]] = {}
    entries = cfg.quantizer.entries
    for branch in ("motion", "vision"):
        if f"{branch}_index" in t:
            idx = t[f"{branch}_index"]
            u, ppl = code_statistics(idx, torch.ones(idx.shape, dtype=torch.bool), entries)
            usage[branch] = {"usage": u, "perplexity": ppl, "distinct_sequences": len(torch.unique(idx, dim=0))}
    check = code_check(
        t.get("motion_index"),
        t["vision_index"][:, None] if "vision_index" in t else None,
        motion,
        vision[:, None] if vision is not None else None,
    )
    report: dict[str, Any] = {
        "checkpoint": str(Path(checkpoint).resolve()),
        "data": [str(Path(d).resolve()) for d in data_dirs],
        "uvmc": cfg.uvmc,
        "camera_slot": camera_slot,
        "cameras": cameras,
        "windows": len(tasks),
        "episodes": len(np.unique(episode)),
        "unlabelled_episodes": skipped,
        "codes_cached": all(cached),
        "codebook_entries": entries,
        "codebook_active": _codebook(model.codebook_status()),
        "codes": usage,
        "code_check": check.to_dict(),
        "code_check_lines": check.lines(),
        "phases": {name: sorted(set(np.asarray(phases)[task_arr == name].tolist())) for name in per_task},
        "retrieval": {"overall": hits.summary().to_dict(), "per_task": per_task},
        "raw_actions": {
            "overall": raw.summary().to_dict(),
            "per_task": {name: raw.summary(task_arr == name).to_dict() for name in per_task},
        },
        "notes": [],
    }
    if motion is not None and vision is not None:
        pairs = task_pairs(motion, vision, tasks, episode)
        report["table12"] = {
            "pairs": [{"source": a, "target": b, "mode": m, "mean": mu} for (a, b), (m, mu) in pairs.items()],
            "per_task": {a: _same_vs_other(pairs, a) for a in per_task},
        }
    else:
        missing = "motion" if motion is None else "vision"
        report["table12"] = None
        report["notes"].append(
            f"a {cfg.uvmc} checkpoint has no {missing} codes: motion -> vision retrieval and Table 12 (motion codes"
            f" against vision codes) cannot be computed; same-branch retrieval only"
        )
    if len(per_task) == 1 and report["table12"] is not None:
        report["notes"].append("one task only: Table 12 has no different-task (SE.DT.) entry")
    return report


def _codebook(status: Any) -> dict[str, Any]:
    return {
        "active": status.active,
        "active_from_step": status.active_from,
        "steps": status.steps,
        "description": status.describe(),
    }


def _action_chunks(ds: Any, samples: np.ndarray) -> torch.Tensor:
    """(n, chunk, D) normalized actions a_t .. a_{t+chunk-1} of the windows ``samples`` (n, 2) of ``ds``, zero past
    the episode end; D the widest action dimension among its episodes."""
    chunk = ds.config.chunk
    dim = max(e.dim for e in ds.episodes)
    out = np.zeros((len(samples), chunk, dim), np.float32)
    for i, (e, t) in enumerate(samples):
        ep = ds.episodes[int(e)]
        steps = np.arange(int(t), min(int(t) + chunk, ep.info.n_frames))
        out[i, : len(steps), : ep.dim] = ep.actions[steps, : ep.dim]
    return torch.from_numpy(out)


def _same_vs_other(pairs: dict[tuple[str, str], tuple[float, float]], a: str) -> dict[str, float | None]:
    """SE.ST. (a vs a) and SE.DT. (a vs every other task, averaged) of one source task."""
    other = [v for (s, b), v in pairs.items() if s == a and b != a]
    return {
        "se_st_mode": pairs[(a, a)][0],
        "se_st_mean": pairs[(a, a)][1],
        "se_dt_mode": float(np.mean([m for m, _ in other])) if other else None,
        "se_dt_mean": float(np.mean([mu for _, mu in other])) if other else None,
    }
