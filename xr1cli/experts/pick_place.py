"""pick_place: pick the cube, place it on the target pad (keypoints ``cube``, ``place``)."""

from __future__ import annotations

from xr1cli.experts import skills
from xr1cli.experts.base import Expert, PlanContext, Segment


class PickPlaceExpert(Expert):
    task = "pick_place"
    carries = ("cube",)

    def plan(self, ctx: PlanContext) -> list[Segment]:
        return skills.pick_and_place(ctx)
