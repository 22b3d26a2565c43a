"""Real hardware's scene: nothing can reset the world or tell success, so the operator does (or nobody does).

Before each episode the operator is asked to set the scene up for the task. At the episode's time limit,
``judge="manual"`` asks them y/n; ``judge="none"`` leaves success unknown (results.json writes ``success: null``
and ``success_measured: false``). There are no keypoints (nothing sees the objects) and no model for an expert.
"""

from __future__ import annotations

from collections.abc import Callable

from xr1cli.errors import unknown_choice
from xr1cli.robots.scene import Episode

JUDGES = ("none", "manual")


class OperatorScene:
    """A task on a real robot, set up and (optionally) judged by the operator.

    Args:
        task: The task's name: its canonical instruction and time limit.
        control_hz: The robot's control rate [Hz] (the time limit in steps).
        judge: ``none`` (success unknown) or ``manual`` (asked y/n at the time limit).
        ask: Asks the operator one line and returns the answer (``input``; tests script it).
    """

    model = None  # no scene model: a scripted expert cannot plan here

    def __init__(self, task: str, control_hz: float, judge: str = "none", ask: Callable[[str], str] = input) -> None:
        from xr1cli.sim.tasks import get_task

        if judge not in JUDGES:
            raise unknown_choice("judge", judge, JUDGES)
        self.task, self.judge, self._ask = get_task(task), judge, ask
        self.max_steps = int(round(self.task.time_limit_s * control_hz))
        self._verdict: bool | None = None

    def reset(self, seed: int | None) -> Episode:
        self._ask(f"set up the scene for '{self.task.name}' (episode seed {seed}), then press Enter: ")
        self._verdict = None
        return Episode(seed, self.task.name, self.task.instructions[0], self.max_steps)

    def success(self, *, final: bool = False) -> bool | None:
        """None without a judge; with one, False until the time limit (the episode runs its course), then the
        operator's y/n (asked once)."""
        if self.judge == "none":
            return None
        if not final:
            return False
        if self._verdict is None:
            while (answer := self._ask("did the episode succeed? [y/n]: ").strip().lower()[:1]) not in ("y", "n"):
                pass
            self._verdict = answer == "y"
        return self._verdict
