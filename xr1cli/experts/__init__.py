"""Scripted experts, one module per task, and their registry (lazy: a module is imported when its task is asked).

The experts are a source of actions for recording (``xr1cli.teleop``) and for deploy (``ExpertSource``), so they
sit below both, with what they plan with: the poses (``poses``) and the differential IK (``ik``). They import
only ``xr1cli.robots`` and ``xr1cli.errors`` (docs/architecture.md, "Layers").

Add one: write ``xr1cli/experts/<task>.py`` with an :class:`~xr1cli.experts.base.Expert` subclass
and add a line to :data:`EXPERTS` (see docs/recording.md).
"""

from __future__ import annotations

import importlib

from xr1cli.errors import unknown_choice
from xr1cli.experts.base import Expert, Segment
from xr1cli.experts.policy import ExpertPolicy

# task name -> "module:class"
EXPERTS: dict[str, str] = {
    "pick_place": "xr1cli.experts.pick_place:PickPlaceExpert",
    "stack": "xr1cli.experts.stack:StackExpert",
    "open_drawer": "xr1cli.experts.open_drawer:OpenDrawerExpert",
    "press_button": "xr1cli.experts.press_button:PressButtonExpert",
    "handover": "xr1cli.experts.handover:HandoverExpert",
}


def make_expert(task: str) -> Expert:
    """The scripted expert of ``task``. Raises UsageError naming the tasks that have one."""
    if task not in EXPERTS:
        raise unknown_choice("task with a scripted expert", task, EXPERTS)
    module, cls = EXPERTS[task].split(":")
    return getattr(importlib.import_module(module), cls)()


def expert_tasks() -> list[str]:
    return sorted(EXPERTS)


__all__ = ["EXPERTS", "Expert", "ExpertPolicy", "Segment", "expert_tasks", "make_expert"]
