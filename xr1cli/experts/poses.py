"""Poses as (7,) vectors ``xyz [m] + quaternion wxyz``, the layout of ``Observation.ee_poses`` and task keypoints.

Small numpy helpers shared by the IK, the experts and the keyboard: composition, rotation about world axes,
interpolation with bounded speed.
"""

from __future__ import annotations

import numpy as np


def pose(xyz: np.ndarray, quat: np.ndarray) -> np.ndarray:
    """Concatenate a position (3,) [m] and a quaternion (4,) wxyz into a (7,) pose."""
    return np.concatenate([np.asarray(xyz, dtype=np.float64), normalize(np.asarray(quat, dtype=np.float64))])


def normalize(quat: np.ndarray) -> np.ndarray:
    """Unit quaternion (4,) wxyz with non-negative w (one representative of the double cover)."""
    q = np.asarray(quat, dtype=np.float64)
    q = q / np.linalg.norm(q)
    return -q if q[0] < 0 else q


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` of two wxyz quaternions (4,)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


def quat_from_axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    """Quaternion wxyz (4,) of a rotation by ``angle`` [rad] about ``axis`` (3,)."""
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis])


def quat_to_mat(quat: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) of a wxyz quaternion."""
    w, x, y, z = normalize(quat)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def yaw_of(quat: np.ndarray) -> float:
    """Heading [rad] of the quaternion's x axis projected on the world xy plane."""
    x_axis = quat_to_mat(quat)[:, 0]
    return float(np.arctan2(x_axis[1], x_axis[0]))


def rotate_world(quat: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    """``quat`` rotated by ``angle`` [rad] about a world-frame ``axis``: ``R(axis, angle) * quat``."""
    return normalize(quat_mul(quat_from_axis_angle(axis, angle), quat))


def angle_between(a: np.ndarray, b: np.ndarray) -> float:
    """Rotation angle [rad] between two orientations (wxyz quaternions)."""
    dot = abs(float(np.dot(normalize(a), normalize(b))))
    return 2.0 * float(np.arccos(min(1.0, dot)))


def slerp(a: np.ndarray, b: np.ndarray, t: float) -> np.ndarray:
    """Spherical interpolation from ``a`` (t = 0) to ``b`` (t = 1), shortest path."""
    a, b = normalize(a), normalize(b)
    dot = float(np.dot(a, b))
    if dot < 0:
        b, dot = -b, -dot
    if dot > 0.9995:
        return normalize(a + t * (b - a))
    theta = np.arccos(dot)
    return normalize((np.sin((1 - t) * theta) * a + np.sin(t * theta) * b) / np.sin(theta))


def interpolate(start: np.ndarray, goal: np.ndarray, t: float) -> np.ndarray:
    """Pose (7,) a fraction ``t`` in [0, 1] of the way from ``start`` to ``goal`` (linear xyz, slerp rotation)."""
    return pose(start[:3] + t * (goal[:3] - start[:3]), slerp(start[3:], goal[3:], t))


def steps_between(start: np.ndarray, goal: np.ndarray, dt: float, max_speed: float, max_rot_speed: float) -> int:
    """Number of control steps of ``dt`` [s] to go from ``start`` to ``goal`` within the speed bounds.

    Args:
        max_speed: Translational bound [m/s].
        max_rot_speed: Rotational bound [rad/s].
    """
    distance = float(np.linalg.norm(goal[:3] - start[:3]))
    rotation = angle_between(start[3:], goal[3:])
    duration = max(distance / max_speed, rotation / max_rot_speed)
    return max(1, int(np.ceil(duration / dt)))
