"""Keyboard teleoperation: keys move the active arm's end-effector target; the IK follows at the control rate.

Runs in real time (one control period per tick, paced by the monotonic clock) on any terminal, including over
SSH: input is read raw from the TTY (:mod:`xr1cli.teleop.terminal`), nothing needs X11. A status line shows the
active arm's pose, its gripper, the episode timer and the keys; a PNG of the external camera is rewritten a few
times a second for a live preview (open it in any image viewer that reloads, or copy it over SSH).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np

from xr1cli.data.episode import EpisodeWriter
from xr1cli.experts.ik import DiffIK
from xr1cli.experts.poses import quat_to_mat, rotate_world
from xr1cli.robots.interface import Observation, action_space
from xr1cli.robots.scene import Episode
from xr1cli.teleop.terminal import RawTerminal
from xr1cli.teleop.trial import Outcome

if TYPE_CHECKING:
    from xr1cli.sim.backend import SimRobot

STEP = 0.01  # [m] per key press
ROT_STEP = np.deg2rad(5.0)  # [rad] per key press
PREVIEW_PERIOD = 0.3  # [s] between preview writes
STATUS_PERIOD = 0.1  # [s] between status line updates
PREVIEW_MIN_SIZE = 320  # [px] the preview is upscaled (nearest) to at least this

# key -> (world axis, sign) for translation and rotation
MOVE = {
    "w": (0, 1),
    "s": (0, -1),
    "up": (0, 1),
    "down": (0, -1),
    "a": (1, 1),
    "d": (1, -1),
    "left": (1, 1),
    "right": (1, -1),
    "r": (2, 1),
    "f": (2, -1),
}
ROTATE = {"u": (0, 1), "o": (0, -1), "i": (1, 1), "k": (1, -1), "j": (2, 1), "l": (2, -1)}
SAVE, DISCARD, QUIT = {"enter"}, {"backspace", "x"}, {"q", "esc"}
GRIPPER, NEXT_ARM = {"space"}, {"tab"}
HELP = "w/s x  a/d y  r/f z  u/o roll  i/k pitch  j/l yaw  space grip  tab arm  enter save  x discard  q quit"


class KeyboardSession:
    """Keyboard trials on a simulated robot; ``trial`` is the recorder's per-episode callback.

    Args:
        sim: A connected-on-use :class:`xr1cli.sim.backend.SimRobot`.
        preview: PNG path rewritten with the external camera; ``None``: no preview.
        terminal: Input/output; default the process's terminal.
        clock: Monotonic clock [s] (tests may speed it up).
    """

    def __init__(
        self,
        sim: SimRobot,
        preview: Path | None = None,
        terminal: RawTerminal | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.sim = sim
        self.description = sim.description
        self.ik = DiffIK(self.description)
        self.preview = preview
        self.terminal = terminal
        self.clock = clock
        self.dt = 1.0 / self.description.control_hz
        self._gripper_step = float(action_space(self.description).max_velocity[self.description.arms[0].dof]) * self.dt
        cams = [c.name for c in self.description.cameras if c.role == "external" and c.name in sim.cameras]
        self.preview_camera = cams[0] if cams else None
        self._window = bool(os.environ.get("DISPLAY")) and _has_gui()

    def trial(self, writer: EpisodeWriter, episode: Episode) -> Outcome:
        """One episode from the reset state, until save / discard / quit / the time limit."""
        terminal = self.terminal or RawTerminal()
        with terminal:
            return self._run(terminal, writer)

    def _run(self, term: RawTerminal, writer: EpisodeWriter) -> Outcome:
        sim, d = self.sim, self.description
        obs = sim.observe()
        self.ik.reset(obs.joint_positions)
        arms = [a.name for a in d.arms]
        targets = {a: self.ik.ee_pose(a) for a in arms}
        command = {a: round(float(g)) * 1.0 for a, g in zip(arms, obs.gripper, strict=True)}
        gripper = dict(command)
        active = 0
        term.line(f"episode seed {writer.meta.seed}: {sim.instruction}")
        term.line(HELP)
        start = self.clock()
        last_status = last_preview = -1e9
        max_steps = sim.max_steps
        for step in range(max_steps):
            keys = term.read_keys(start + step * self.dt) if step else []
            arm = arms[active]
            for key in keys:
                if key in MOVE:
                    axis, sign = MOVE[key]
                    targets[arm] = targets[arm].copy()
                    targets[arm][axis] += sign * STEP
                elif key in ROTATE:
                    axis, sign = ROTATE[key]
                    targets[arm] = np.concatenate(
                        [targets[arm][:3], rotate_world(targets[arm][3:], np.eye(3)[axis], sign * ROT_STEP)]
                    )
                elif key in GRIPPER:
                    command[arm] = 1.0 - command[arm]
                elif key in NEXT_ARM and len(arms) > 1:
                    active = (active + 1) % len(arms)
                    arm = arms[active]
                    targets[arm] = self.ik.ee_pose(arm)  # resynchronise with where it actually is
                elif key in SAVE:
                    return self._end(term, "saved", keep=True)
                elif key in DISCARD:
                    return self._end(term, "discarded", keep=False)
                elif key in QUIT:
                    return self._end(term, "quit, discarded", keep=False, quit=True)
            for a in arms:
                gripper[a] += float(np.clip(command[a] - gripper[a], -self._gripper_step, self._gripper_step))
            q = self.ik.solve(targets)
            action = np.concatenate([np.r_[q[self.ik.arm_slice(a)], gripper[a]] for a in arms])
            writer.add_step(obs.images, obs.state(d), action, obs.ee_poses)
            sim.act(action)
            obs = sim.observe()
            now = self.clock()
            if now - last_status >= STATUS_PERIOD:
                last_status = now
                term.status(self._status(arm, obs, gripper[arm], (step + 1) * self.dt, max_steps * self.dt))
            if now - last_preview >= PREVIEW_PERIOD:
                last_preview = now
                self._show(obs)
        return self._end(term, "time limit reached: saved", keep=True)

    def _end(self, term: RawTerminal, what: str, keep: bool, quit: bool = False) -> Outcome:
        success = bool(self.sim.success())
        term.line(f"episode {what} (task {'succeeded' if success else 'not solved'})")
        return Outcome(success=success, keep=keep, quit=quit)

    def _status(self, arm: str, obs: Observation, grip: float, t: float, limit: float) -> str:
        pose = obs.ee_poses[arm]
        r = quat_to_mat(pose[3:])
        rpy = np.rad2deg(
            [np.arctan2(r[2, 1], r[2, 2]), -np.arcsin(np.clip(r[2, 0], -1, 1)), np.arctan2(r[1, 0], r[0, 0])]
        )
        x, y, z = pose[:3]
        state = "closed" if grip > 0.5 else "open"
        return (
            f"[{arm}] xyz {x:+.3f} {y:+.3f} {z:+.3f} m  rpy {rpy[0]:+4.0f} {rpy[1]:+4.0f} {rpy[2]:+4.0f} deg  "
            f"grip {state}  t {t:5.1f}/{limit:.0f} s | {HELP}"
        )

    def _show(self, obs: Observation) -> None:
        if self.preview_camera is None:
            return
        image = obs.images.get(self.preview_camera)
        if image is None:
            return
        scale = max(1, int(np.ceil(PREVIEW_MIN_SIZE / max(image.shape[:2]))))
        bgr = cv2.cvtColor(
            cv2.resize(image, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST), cv2.COLOR_RGB2BGR
        )
        if self.preview is not None:
            self.preview.parent.mkdir(parents=True, exist_ok=True)
            tmp = self.preview.with_name(self.preview.stem + ".tmp.png")
            cv2.imwrite(str(tmp), bgr)
            os.replace(tmp, self.preview)  # a viewer never sees a half-written file
        if self._window:
            try:
                cv2.imshow("xr1 teleop", bgr)
                cv2.waitKey(1)
            except cv2.error:
                self._window = False


def _has_gui() -> bool:
    """Whether this OpenCV build can open windows (the headless wheel cannot)."""
    info = cv2.getBuildInformation()
    gui = next((line for line in info.splitlines() if line.strip().startswith("GUI:")), "")
    return "NONE" not in gui.upper() and bool(gui)
