"""The control loop: observe, get the next action (predicting a chunk when one is due), make it safe, act.

Runs over the one robot interface and the one safety filter (applied once to every command), so the same loop
drives the simulation and CAN motors; a scene (:mod:`xr1cli.robots.scene`) says when the task is done. With ``realtime`` the
loop is paced to the wall clock at the embodiment's control rate; otherwise it runs as fast as the backend allows
(a simulation advances its own clock in ``act``). Cycle times are measured either way.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from xr1cli.errors import SafetyError
from xr1cli.robots.interface import Observation, Robot
from xr1cli.robots.safety import ActionFilter
from xr1cli.robots.scene import Scene


@dataclass
class LoopTiming:
    """Per-step cycle times [s] and deadlines missed against the control period."""

    period: float
    cycles: list[float] = field(default_factory=list)
    missed: int = 0

    def add(self, seconds: float) -> None:
        self.cycles.append(seconds)
        self.missed += seconds > self.period

    def summary(self) -> dict[str, float]:
        if not self.cycles:
            return {"steps": 0, "p50_ms": 0.0, "p99_ms": 0.0, "max_ms": 0.0, "missed_deadlines": 0}
        c = np.asarray(self.cycles) * 1000.0
        return {
            "steps": len(c),
            "p50_ms": float(np.percentile(c, 50)),
            "p99_ms": float(np.percentile(c, 99)),
            "max_ms": float(c.max()),
            "missed_deadlines": int(self.missed),
        }


@dataclass
class StepRecord:
    """One control step as the recorder sees it."""

    observation: Observation
    action: np.ndarray  # (D,) the command that was sent (after the safety layer)


@dataclass
class EpisodeOutcome:
    success: bool | None  # None: the scene cannot tell (real hardware without a judge)
    steps: int
    timing: LoopTiming
    stopped_by: str | None = None  # why the loop ended early ("success", "safety: …"), or None at the time limit


def run_episode(
    robot: Robot,
    next_action: Callable[[int, Observation], np.ndarray],
    max_steps: int,
    *,
    first_observation: Observation,
    safety: ActionFilter,
    scene: Scene | None = None,
    on_step: Callable[[StepRecord], None] | None = None,
    realtime: bool = False,
) -> EpisodeOutcome:
    """Run one episode from ``first_observation`` (the robot is already reset or homed).

    Args:
        robot: A connected robot.
        next_action: A chunk execution strategy's ``next_action(step, observation)``.
        max_steps: Time limit in control steps.
        first_observation: The observation after reset.
        safety: The run's safety filter, reset to the episode's first state: every action passes it once before
            it reaches the robot; raising stops the episode (the robot holds).
        scene: Polled for success after each step (the episode ends as soon as it is true) and asked for the
            final word at the time limit; None: no scene (success is unknown).
        on_step: Called with every executed step (e.g. an episode writer).
        realtime: Pace the loop to the wall clock at the control rate.
    """
    timing = LoopTiming(robot.control_period)
    observation = first_observation
    deadline = time.perf_counter()
    for step in range(max_steps):
        start = time.perf_counter()
        action = np.asarray(next_action(step, observation), dtype=np.float64)
        try:
            command = safety(action)
        except SafetyError as e:
            return EpisodeOutcome(failed(scene), step, timing, stopped_by=f"safety: {e}")
        if on_step is not None:
            on_step(StepRecord(observation, command))
        robot.act(command)
        busy = time.perf_counter() - start
        if realtime:
            # observe at the end of the period the command was for, as a simulation's act() does: observing right
            # after act() would hand the next prediction the state from before this command took effect
            deadline += robot.control_period
            delay = deadline - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            else:
                deadline = time.perf_counter()  # late: do not try to catch up with a burst
        observed = time.perf_counter()
        observation = robot.observe()
        timing.add(busy + time.perf_counter() - observed)
        if scene is not None and scene.success() is True:
            return EpisodeOutcome(True, step + 1, timing, stopped_by="success")
    return EpisodeOutcome(scene.success(final=True) if scene is not None else None, max_steps, timing)


def failed(scene: Scene | None) -> bool | None:
    """The success of an episode stopped early (safety, a trip): False, or None where the scene cannot tell."""
    return None if scene is None or scene.success() is None else False
