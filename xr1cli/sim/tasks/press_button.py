"""press_button: press a spring-returned button down past a depth."""

from __future__ import annotations

import mujoco
import numpy as np

from xr1cli.robots.description import Workspace
from xr1cli.sim.scene import WORLD_CONAFFINITY, WORLD_CONTYPE
from xr1cli.sim.tasks.base import Task
from xr1cli.sim.tasks.common import GEOM, pose, sample_xy, table_z

BASE_HALF = [0.04, 0.04, 0.015]  # [m]
CAP_RADIUS, CAP_HALF = 0.02, 0.01  # [m]
TRAVEL = 0.012  # [m] to the hard stop
PRESS_SUCCESS = 0.006  # [m] pressed at least this deep
PRESS_KEYPOINT = 0.009  # [m] the "button_pressed" keypoint: past the threshold, before the stop
SPRING = 300.0  # [N/m]


class PressButton(Task):
    name = "press_button"
    instructions = (
        "press the red button",
        "push the red button down",
        "press down on the button",
        "push the button on the table",
    )
    time_limit_s = 10.0
    latching = True  # the spring returns the button; having pressed it is what counts
    recolor_geoms = (("part", ("button",)), ("surface", ("button_base",)))

    def build(self, spec: mujoco.MjSpec, workspace: Workspace) -> None:
        base = spec.worldbody.add_body(name="button_base", pos=[0.0, 0.0, 0.0])
        base.add_geom(
            name="button_base",
            type=GEOM.mjGEOM_BOX,
            size=BASE_HALF,
            pos=[0, 0, BASE_HALF[2]],
            rgba=[0.3, 0.3, 0.33, 1.0],
            contype=WORLD_CONTYPE,
            conaffinity=WORLD_CONAFFINITY,
        )
        cap = base.add_body(name="button", pos=[0, 0, 2 * BASE_HALF[2]])
        cap.add_joint(
            name="button_slide",
            type=mujoco.mjtJoint.mjJNT_SLIDE,
            axis=[0, 0, 1],
            range=[-TRAVEL, 0.0],
            stiffness=[SPRING, 0, 0],
            springref=0.0,
            damping=1.0,
            solref_limit=[0.004, 1.0],  # a hard stop (the default 0.02 s lets a pushing finger sink ~8 mm past it)
        )
        cap.add_geom(
            name="button",
            type=GEOM.mjGEOM_CYLINDER,
            size=[CAP_RADIUS, CAP_HALF, 0],
            pos=[0, 0, CAP_HALF],
            rgba=[0.9, 0.1, 0.1, 1.0],
            mass=0.02,
            contype=WORLD_CONTYPE,
            conaffinity=WORLD_CONAFFINITY,
        )
        # The base is welded to the world, so MuJoCo's parent-child filter does not apply: without this the cap
        # presses into its own base's contact and needs ~100 N at the fingers to travel (more than the Damiao
        # motors of docs/hardware.md deliver; the sim's stiff position servos pushed through it).
        spec.add_exclude(bodyname1="button_base", bodyname2="button")

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator, workspace: Workspace) -> None:
        (xy,) = sample_xy(rng, workspace, 1, min_separation=0.0, regions=[((-0.8, 0.8), (-0.8, 0.8))])
        model.body("button_base").pos = [*xy, table_z(workspace)]
        j = model.joint("button_slide")
        data.qpos[j.qposadr[0]] = 0.0
        data.qvel[j.dofadr[0]] = 0.0

    def depth(self, model: mujoco.MjModel, data: mujoco.MjData) -> float:
        """How far the button is pressed in [m]."""
        return -float(data.qpos[model.joint("button_slide").qposadr[0]])

    def success(self, model: mujoco.MjModel, data: mujoco.MjData) -> bool:
        return self.depth(model, data) >= PRESS_SUCCESS

    def solve(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        j = model.joint("button_slide")
        data.qpos[j.qposadr[0]] = -PRESS_KEYPOINT
        data.qvel[j.dofadr[0]] = 0.0

    def keypoints(self, model: mujoco.MjModel, data: mujoco.MjData) -> dict[str, np.ndarray]:
        base = data.body("button_base").xpos
        rest_top = base + [0, 0, 2 * BASE_HALF[2] + 2 * CAP_HALF]  # cap top when released
        return {
            "button": pose(rest_top),
            "button_pressed": pose(rest_top - [0, 0, PRESS_KEYPOINT]),
        }
