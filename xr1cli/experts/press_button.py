"""press_button: close the fingers, come down over the button, press it past the threshold, come back up.

Keypoints: ``button`` (the cap's top at rest), ``button_pressed`` (the cap's top pressed past the threshold).
"""

from __future__ import annotations

import numpy as np

from xr1cli.experts import skills
from xr1cli.experts.base import CLOSED, Expert, PlanContext, Segment, at, release_and_lift

ABOVE = 0.08  # [m] approach height above the cap
PRESS_EXTRA = 0.002  # [m] the fingertips aim this far below the pressed keypoint (the hard stop is deeper)
HOLD = 4  # [control steps] held pressed


class PressButtonExpert(Expert):
    task = "press_button"

    def plan(self, ctx: PlanContext) -> list[Segment]:
        top, pressed = ctx.keypoints["button"][:3], ctx.keypoints["button_pressed"][:3]
        arm = skills.nearest_arm(ctx, top)
        quat = ctx.grasp_down(arm, np.array([1.0, 0.0, 0.0, 0.0]))
        return [
            skills.approach(ctx, "above", arm, at(top + [0, 0, ABOVE], quat), CLOSED),
            Segment("touch", {arm: at(top + [0, 0, 0.01], quat)}, max_speed=0.12),
            Segment("press", {arm: at(pressed - [0, 0, PRESS_EXTRA], quat)}, max_speed=0.04, settle=HOLD),
            Segment("release", {arm: at(top + [0, 0, ABOVE], quat)}, max_speed=0.15),
        ]

    def recover(self, ctx: PlanContext) -> list[Segment]:
        # the plan presses with closed fingers: only lift clear (off the button, out from beside its base)
        return release_and_lift(ctx, release=None)
