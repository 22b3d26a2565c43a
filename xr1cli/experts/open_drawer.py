"""open_drawer: grasp the handle bar from above, fingers closing across it, pull along the drawer's axis.

Keypoints: ``drawer_handle`` (the bar's centre; x axis = the pull direction, y along the bar) and
``drawer_open`` (where the bar's centre is once the drawer is open far enough).
"""

from __future__ import annotations

import numpy as np

from xr1cli.experts import skills
from xr1cli.experts.base import CLOSED, Expert, PlanContext, Segment, at, release_and_lift
from xr1cli.experts.poses import quat_to_mat

ABOVE = 0.10  # [m] approach height above the bar
PULL_EXTRA = 0.015  # [m] pulled past the keypoint, for the slack of the grasp
# Half open: the rear finger must fit between the bar and the drawer face, and both fingers must clear the bar
# when the hand leaves it.
HALF_OPEN = 0.5


class OpenDrawerExpert(Expert):
    task = "open_drawer"

    def plan(self, ctx: PlanContext) -> list[Segment]:
        handle, opened = ctx.keypoints["drawer_handle"], ctx.keypoints["drawer_open"]
        pull = quat_to_mat(handle[3:])[:, 0]
        arm = skills.nearest_arm(ctx, handle)
        bar = handle[:3]
        end = opened[:3] + PULL_EXTRA * pull
        quat = ctx.grasp_down(arm, handle[3:], across=pull, at_point=np.stack([bar + [0, 0, ABOVE], bar, end]))
        return [
            skills.approach(ctx, "above handle", arm, at(bar + [0, 0, ABOVE], quat), HALF_OPEN),
            Segment("grasp", {arm: at(bar, quat)}, max_speed=0.1),
            Segment("close", gripper={arm: CLOSED}, settle=skills.CLOSE_SETTLE),
            Segment("pull", {arm: at(end, quat)}, max_speed=0.08, settle=2),
            Segment("release", gripper={arm: HALF_OPEN}, settle=skills.OPEN_SETTLE),
            Segment("retreat", {arm: at(end + [0, 0, ABOVE], quat)}, max_speed=0.15),
        ]

    def recover(self, ctx: PlanContext) -> list[Segment]:
        # half open, as the plan releases the bar: wider, the rear finger would strike the drawer's face
        return release_and_lift(ctx, release=HALF_OPEN)
