"""handover: the first (left) arm picks the cube and brings it to the meeting point; the second arm takes it from
the side, under the first hand's fingers; the first lets go and withdraws; the second carries it to the zone.

Keypoints: ``cube``, ``handover`` (the meeting point, cube centre), ``place`` (the cube's centre in the zone).
The giver holds the cube by its upper part, the taker by its lower part, both pinching it along world x, so the
fingers of the two hands pass each other with a few millimetres to spare.

An arm that cannot point its gripper sideways at the meeting point (the IK is asked first; small 6-DoF arms with
narrow wrist ranges) gets the relay instead: the giver sets the cube down on the table under the meeting point,
and the taker picks it up from there, top-down.
"""

from __future__ import annotations

import numpy as np

from xr1cli.errors import UsageError
from xr1cli.experts import skills
from xr1cli.experts.base import CLOSED, OPEN, Expert, PlanContext, Segment, at, holding, release_and_lift
from xr1cli.experts.poses import quat_to_mat

GIVER_OFFSET = 0.013  # [m] the giver's TCP sits this far above the cube centre
TAKER_OFFSET = -0.013  # [m] the taker's TCP sits this far below it
TAKER_APPROACH = 0.12  # [m] the taker's pre-grasp stand-off, along its approach
CARRY_DROP = 0.022  # [m] the taker's TCP above the placed cube centre at release: its horizontal hand clears the table


class HandoverExpert(Expert):
    task = "handover"
    hand_collision = False  # the hands must come within a centimetre of each other

    def plan(self, ctx: PlanContext) -> list[Segment]:
        if len(ctx.description.arms) < 2:
            raise UsageError(f"task 'handover' needs 2 arms; robot '{ctx.description.name}' has 1")
        giver, taker = ctx.description.arms[0].name, ctx.description.arms[1].name
        cube, meet, goal = ctx.keypoints["cube"], ctx.keypoints["handover"][:3], ctx.keypoints["place"]
        if holding(ctx, "cube") == taker:  # a takeover after the exchange: the taker carries on to the zone
            sideways = abs(quat_to_mat(ctx.ee_poses[taker][3:])[2, 2]) < 0.7  # its approach axis is not vertical
            return skills.carry_on(ctx, taker, cube, goal, min_release_height=CARRY_DROP if sideways else 0.0)
        x = np.array([1.0, 0.0, 0.0])

        grasp_quat = ctx.grasp_down(giver, cube[3:])
        give_quat = ctx.grasp_down(giver, np.array([1.0, 0.0, 0.0, 0.0]), across=x)
        # from the taker's own side of the meeting point: its home, wherever a policy left the hand
        approach = np.array([0.0, np.sign(meet[1] - ctx.home(taker)[1]) or -1.0, 0.0])
        take_quat = ctx.orient(taker, approach, x)
        take = meet + [0.0, 0.0, TAKER_OFFSET]

        give = at(meet + [0, 0, GIVER_OFFSET], give_quat)
        taker_ok = ctx.reachable is None or ctx.reachable(taker, at(take, take_quat))
        if not (taker_ok and (ctx.reachable is None or ctx.reachable(giver, give))):
            return self._relay(ctx, giver, taker, cube, meet, goal)

        high = cube[:3] + [0, 0, GIVER_OFFSET]
        plan = [
            skills.approach(ctx, "pre-grasp", giver, at(high + [0, 0, skills.APPROACH], grasp_quat), OPEN, park=False),
            Segment("grasp", {giver: at(high, grasp_quat)}, max_speed=0.12),
            Segment("close", gripper={giver: CLOSED}, settle=skills.CLOSE_SETTLE),
            Segment("lift", {giver: at(high + [0, 0, skills.LIFT], grasp_quat)}, max_speed=0.15),
            Segment(
                "to middle",
                {
                    giver: at(meet + [0, 0, GIVER_OFFSET], give_quat),
                    taker: at(take - TAKER_APPROACH * approach, take_quat),
                },
                {taker: OPEN},
                gripper_first=True,
                settle=4,
            ),
            Segment("take approach", {taker: at(take, take_quat)}, max_speed=0.08),
            Segment("take close", gripper={taker: CLOSED}, settle=skills.CLOSE_SETTLE),
            Segment("give release", gripper={giver: OPEN}, settle=skills.OPEN_SETTLE),
            Segment(
                "give retreat", {giver: at(meet + [0, 0, GIVER_OFFSET + skills.APPROACH], give_quat)}, max_speed=0.12
            ),
        ]
        release = goal[:3] + [0.0, 0.0, CARRY_DROP]
        plan += [
            Segment("transport", {taker: at(release + [0, 0, skills.APPROACH], take_quat)}),
            Segment("lower", {taker: at(release, take_quat)}, max_speed=0.1),
            Segment("release", gripper={taker: OPEN}, settle=skills.OPEN_SETTLE + 6),
            Segment("retreat", {taker: at(release - TAKER_APPROACH * approach, take_quat)}, max_speed=0.12),
        ]
        return plan

    def recover(self, ctx: PlanContext) -> list[Segment]:
        # Only the taker keeps the cube (plan() carries on from there); the giver's plan starts with its pick.
        taker = ctx.description.arms[-1].name
        return release_and_lift(ctx, OPEN, keep=(taker,) if holding(ctx, "cube") == taker else ())

    def _relay(
        self, ctx: PlanContext, giver: str, taker: str, cube: np.ndarray, meet: np.ndarray, goal: np.ndarray
    ) -> list[Segment]:
        """Hand over through the table: the giver places the cube under the meeting point, the taker picks it."""
        quat = ctx.grasp_down(giver, cube[3:])
        middle = np.concatenate([[meet[0], meet[1], cube[2]], cube[3:]])  # cube centre on the table, same yaw
        plan = skills.pick(ctx, giver, cube, quat) + skills.place(ctx, giver, middle, quat)
        withdraw = ctx.home(giver)  # the giver goes back home, out of the taker's way
        plan.append(Segment("give withdraw", {giver: withdraw}, max_speed=0.2))
        # The cube turned with the giver's hand: its yaw now is the hand's, up to a quarter turn (a cube).
        take_quat = ctx.grasp_down(taker, quat)
        return plan + skills.pick(ctx, taker, middle, take_quat, park=False) + skills.place(ctx, taker, goal, take_quat)
