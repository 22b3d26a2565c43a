"""A run's window config as its config.json stores it (``data.window``), read back."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import fields
from typing import Any

from xr1cli.data.windows import WindowConfig
from xr1cli.errors import CheckpointError
from xr1cli.sample_layout import SIM_FPS


def read_window(config: dict[str, Any]) -> WindowConfig:
    """The window config of a checkpoint's (or run's) config.json.

    Checkpoints written before the gaps were in seconds hold ``frame_gap`` / ``human_frame_gap`` in frames; they
    are read as that many frames at the rate of the run's robot episodes / human videos (its ``robots`` section),
    so such a run resumes, encodes and gives stage-2 targets as before on data at that rate.

    Raises:
        CheckpointError: a field is unknown.
    """
    w = dict(config["data"]["window"])
    w["image_size"] = tuple(w["image_size"])
    if "frame_gap" in w and "human_frame_gap" in w:
        robots = list(config.get("robots", {}).values())
        w["frame_gap_s"] = w.pop("frame_gap") / _rate(r for r in robots if not r.get("human_video"))
        w["human_frame_gap_s"] = w.pop("human_frame_gap") / _rate(r for r in robots if r.get("human_video"))
    unknown = set(w) - {f.name for f in fields(WindowConfig)}
    if unknown:
        raise CheckpointError(
            f"checkpoint config has unknown field data.window.{sorted(unknown)[0]} (another xr1 version?)"
        )
    return WindowConfig(**w)  # a field it lacks came later and is a loading setting (decode_threads): today's


def _rate(robots: Iterable[dict[str, Any]]) -> float:
    """The one frame rate of these embodiments [Hz]; SIM_FPS where they name none or several."""
    rates = {float(r["fps"]) for r in robots if "fps" in r}
    return rates.pop() if len(rates) == 1 else SIM_FPS
