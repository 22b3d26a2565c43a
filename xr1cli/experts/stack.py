"""stack: pick the cube, put it on the base cube (keypoints ``cube``, ``place`` = the cube's centre when stacked)."""

from __future__ import annotations

from xr1cli.experts import skills
from xr1cli.experts.base import Expert, PlanContext, Segment


class StackExpert(Expert):
    task = "stack"
    carries = ("cube",)

    def plan(self, ctx: PlanContext) -> list[Segment]:
        return skills.pick_and_place(ctx)
