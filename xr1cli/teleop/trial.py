"""What a recording trial is: a callable that runs one episode and says how it ended.

Both the session that drives trials (:mod:`xr1cli.teleop.recorder`) and the trials themselves (the keyboard's,
:mod:`xr1cli.teleop.keyboard`; the leader arms', :mod:`xr1cli.teleop.leader`; the scripted expert's; the
corrections', :mod:`xr1cli.teleop.corrections`) use these; keeping them here means neither imports the other
for them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from xr1cli.data.episode import EpisodeWriter
from xr1cli.robots.scene import Episode


@dataclass(frozen=True)
class Outcome:
    """How a trial ended: whether the task succeeded, whether to keep its episode, whether to stop the session."""

    success: bool
    keep: bool
    quit: bool = False
    note: str = ""
    fault: str = ""  # a hardware fault ended the trial (leader teleop): the session stops and reports this line
    solved_before_takeover: bool = False  # a correction trial whose policy solved the task: nothing to correct


# A trial runs one episode from the reset state (the scene's reset returned ``episode``), writing its steps.
Trial = Callable[[EpisodeWriter, Episode], Outcome]

__all__ = ["Outcome", "Trial"]
