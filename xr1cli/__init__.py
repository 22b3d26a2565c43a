"""xr1: the XR-1 vision-language-action method as one command-line program, and a Python face for your own loop.

The public names (docs/python-api.md), loaded when first used so that ``import xr1cli`` (and every CLI command that
needs no model) never imports torch or MuJoCo:

- :class:`Policy` — a trained stage-2/3 checkpoint: ``Policy.from_checkpoint(path)``, ``predict_chunk(...)``.
- :class:`ChunkedPolicy` — a policy behind a chunk execution strategy (``guided:10`` ...): ``reset(instruction,
  seed)``, then ``act(observation)`` hands out one action per control step.
- :class:`EpisodeWriter` — one crash-safe MCAP episode; ``EpisodeWriter.for_robot(folder, robot, ...)`` takes a
  robot description already loaded.
- :class:`Observation` — what a robot sees and feels at one instant (the input of ``act``).
- :func:`load_robot` — a robot description from a name or a folder (``robot.toml``).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.3.0"

# public name -> "module:attribute"; imported on first use (python-can's lazy interface registry)
PUBLIC: dict[str, str] = {
    "Policy": "xr1cli.policy:Policy",
    "ChunkedPolicy": "xr1cli.deploy.sources:ChunkedPolicy",
    "EpisodeWriter": "xr1cli.data.writer:EpisodeWriter",
    "Observation": "xr1cli.robots.interface:Observation",
    "load_robot": "xr1cli.robots.description:load_robot",
}

__all__ = ["ChunkedPolicy", "EpisodeWriter", "Observation", "Policy", "__version__", "load_robot"]  # PUBLIC's

if TYPE_CHECKING:
    from xr1cli.data.writer import EpisodeWriter
    from xr1cli.deploy.sources import ChunkedPolicy
    from xr1cli.policy import Policy
    from xr1cli.robots.description import load_robot
    from xr1cli.robots.interface import Observation


def __getattr__(name: str) -> Any:
    if name not in PUBLIC:
        raise AttributeError(f"module 'xr1cli' has no attribute '{name}'")
    module, attribute = PUBLIC[name].split(":")
    value = getattr(importlib.import_module(module), attribute)
    globals()[name] = value  # the next access is a plain attribute
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *PUBLIC])
