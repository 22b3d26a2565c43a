"""Reusable pieces of plans: pick, place, choose an arm. Heights are offsets from keypoints [m]."""

from __future__ import annotations

import numpy as np

from xr1cli.experts.base import CLEAR_HEIGHT, CLOSED, OPEN, PlanContext, Segment, at, holding

APPROACH = 0.10  # [m] pre-grasp / pre-place height above the grasp point
LIFT = 0.14  # [m] carrying height above the grasp point
GRASP_DEPTH = 0.0  # [m] the TCP goes to the object centre (plus this, up)
RELEASE_DROP = 0.006  # [m] the object is let go this far above its resting place
CLOSE_SETTLE = 6  # [control steps] after the gripper command reaches "closed"
OPEN_SETTLE = 4  # [control steps] after the gripper command reaches "open"
AT_GOAL = 0.012  # [m] a held object's centre this close to its goal is there: it is let go where it is
CARRY_SPEED = 0.12  # [m/s] transporting an object a hand held already at takeover (its grasp may be off-centre)


def nearest_arm(ctx: PlanContext, point: np.ndarray) -> str:
    """The arm whose end-effector is closest (in y) to ``point`` now (the grasp: placing is more tolerant)."""
    arms = [a.name for a in ctx.description.arms]
    return min(arms, key=lambda a: abs(ctx.ee_poses[a][1] - point[1]))


def plan_grasp(ctx: PlanContext, obj: np.ndarray, goal: np.ndarray) -> tuple[str, np.ndarray]:
    """The arm and top-down grasp orientation to carry ``obj`` (7,) to ``goal`` (7,).

    Arms are tried in order of the farther of the two points (in y, from where the hand starts), so the idle arm
    parks on the side nobody works on; the first yaw whose whole path (grasp, lift, carry, place) the IK reaches
    wins; else the first arm's nearest yaw.
    """

    def spread(arm: str) -> float:
        y = ctx.ee_poses[arm][1]
        return max(abs(y - obj[1]), abs(y - goal[1]))

    arms = sorted((a.name for a in ctx.description.arms), key=spread)
    path = np.stack([obj[:3] + [0, 0, APPROACH], obj[:3], goal[:3] + [0, 0, LIFT], goal[:3] + [0, 0, RELEASE_DROP]])
    for arm in arms:
        quat = ctx.grasp_down(arm, obj[3:], at_point=path, strict=True)
        if quat is not None:
            return arm, quat
    return arms[0], ctx.grasp_down(arms[0], obj[3:])  # type: ignore[return-value]


PARK_OUT = 0.12  # [m] an idle arm moves this far outward (away from the workspace centre, in y) out of the way


def park_others(ctx: PlanContext, arm: str) -> dict[str, np.ndarray]:
    """Targets that move every arm but ``arm`` outward from the workspace centre, clear of the working hand.

    Measured from each arm's home pose, not from where it is: a plan that starts mid-task parks an arm in the
    same place as one from reset, however often it is replanned."""
    cy = ctx.description.workspace.reach_center[1]
    out = {}
    for other in ctx.description.arms:
        if other.name != arm:
            p = ctx.home(other.name).copy()
            p[1] += PARK_OUT * (1.0 if p[1] >= cy else -1.0)
            out[other.name] = p
    return out


def approach(ctx: PlanContext, name: str, arm: str, target: np.ndarray, gripper: float, park: bool = True) -> Segment:
    """Set ``arm``'s gripper (0 open .. 1 closed) first, then move it to ``target`` (7,) (the other arms parked
    out of the way unless ``park`` is False)."""
    return Segment(name, {arm: target, **(park_others(ctx, arm) if park else {})}, {arm: gripper}, gripper_first=True)


def pick(
    ctx: PlanContext, arm: str, obj: np.ndarray, grasp_quat: np.ndarray | None = None, park: bool = True
) -> list[Segment]:
    """Open, pre-grasp above ``obj`` (its (7,) centre pose), descend, close, lift. Ends holding it at lift height.

    ``park`` moves the other arms out of the way first.
    """
    quat = ctx.grasp_down(arm, obj[3:]) if grasp_quat is None else grasp_quat
    grasp = obj[:3] + [0.0, 0.0, GRASP_DEPTH]
    return [
        approach(ctx, "pre-grasp", arm, at(grasp + [0, 0, APPROACH], quat), OPEN, park=park),
        Segment("grasp", {arm: at(grasp, quat)}, max_speed=0.12),
        Segment("close", gripper={arm: CLOSED}, settle=CLOSE_SETTLE),
        Segment("lift", {arm: at(grasp + [0, 0, LIFT], quat)}, max_speed=0.15),
    ]


def place(ctx: PlanContext, arm: str, place_pose: np.ndarray, quat: np.ndarray) -> list[Segment]:
    """Carry to above ``place_pose`` (where the object's centre should end up), lower, open, retreat up."""
    goal = place_pose[:3] + [0.0, 0.0, GRASP_DEPTH + RELEASE_DROP]
    return [
        Segment("transport", {arm: at(goal + [0, 0, LIFT], quat)}),
        Segment("lower", {arm: at(goal, quat)}, max_speed=0.1),
        Segment("release", gripper={arm: OPEN}, settle=OPEN_SETTLE),
        Segment("retreat", {arm: at(goal + [0, 0, APPROACH], quat)}, max_speed=0.15),
    ]


def pick_and_place(ctx: PlanContext, obj: str = "cube", goal: str = "place") -> list[Segment]:
    """Pick keypoint ``obj`` with the arm that suits it and ``goal`` best, and set it down at keypoint ``goal``.

    A hand that holds ``obj`` already (a takeover mid-task) carries it on to ``goal`` instead (:func:`carry_on`)."""
    obj_pose, goal_pose = ctx.keypoints[obj], ctx.keypoints[goal]
    held = holding(ctx, obj)
    if held is not None:
        return carry_on(ctx, held, obj_pose, goal_pose)
    arm, quat = plan_grasp(ctx, obj_pose, goal_pose)
    return pick(ctx, arm, obj_pose, quat) + place(ctx, arm, goal_pose, quat)


def carry_on(
    ctx: PlanContext, arm: str, obj: np.ndarray, goal: np.ndarray, min_release_height: float = 0.0
) -> list[Segment]:
    """Place ``obj`` (7,), which ``arm`` holds however it was grasped, at ``goal`` (7,): :func:`place` with the
    hand where it is on the object (its orientation now, the TCP's offset from the object's centre), so the
    object's centre, not the TCP, comes down on ``goal``. ``min_release_height`` [m]: the TCP stays at least this
    far above ``goal`` at release (a sideways hand clearing the table)."""
    hand = ctx.ee_poses[arm]
    if np.linalg.norm(obj[:3] - goal[:3]) < AT_GOAL:  # set down where it belongs already: let go and retreat
        return place(ctx, arm, obj, hand[3:])[2:]
    target = goal.copy()
    target[:3] += hand[:3] - obj[:3] - [0.0, 0.0, GRASP_DEPTH]
    target[2] = max(target[2], goal[2] + min_release_height - GRASP_DEPTH - RELEASE_DROP)
    segments = place(ctx, arm, target, hand[3:])
    segments[0].max_speed = CARRY_SPEED  # an object pinched off its centre slips out of a fast transport
    clear_z = ctx.description.workspace.table_center[2] + CLEAR_HEIGHT
    if hand[2] < clear_z:  # straight up first: carried off low, it would drag along the table
        segments.insert(0, Segment("lift", {arm: at([hand[0], hand[1], clear_z], hand[3:])}, max_speed=0.15))
    # the grip first: a policy may have been closing the hand when the expert took over
    return [Segment("close", gripper={arm: CLOSED}, settle=CLOSE_SETTLE), *segments]
