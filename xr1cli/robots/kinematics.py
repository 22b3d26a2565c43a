"""Published arm kinematics: DH / modified-DH forward kinematics and ``kinematics.toml``.

A robot folder may hold a ``kinematics.toml`` with each arm's published kinematic parameters (format:
``docs/robots.md``). ``tests/robots/test_kinematics.py`` checks the MJCF against them, so an MJCF written by hand
cannot drift from the datasheet.

Conventions:

- ``"dh"`` (standard, Denavit–Hartenberg): row ``[d, a, alpha, theta_offset]``,
  ``prev_T_i = Rz(theta) Tz(d) Tx(a) Rx(alpha)``.
- ``"mdh"`` (Craig's modified): row ``[a, alpha, d, theta_offset]``,
  ``prev_T_i = Rx(alpha) Tx(a) Rz(theta) Tz(d)``.

In both, ``theta = q + theta_offset`` with ``q`` the MuJoCo joint position [rad]; lengths [m], angles [rad].
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from xr1cli.errors import RobotDescriptionError
from xr1cli.tomlfields import Key, Schema, read_checked, read_toml

CONVENTIONS = ("dh", "mdh")
KINEMATICS_FILE = "kinematics.toml"


def rot_x(angle: float) -> np.ndarray:
    """Homogeneous rotation about x by ``angle`` [rad]. Shape (4, 4)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]], dtype=np.float64)


def rot_z(angle: float) -> np.ndarray:
    """Homogeneous rotation about z by ``angle`` [rad]. Shape (4, 4)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], dtype=np.float64)


def translation(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> np.ndarray:
    """Homogeneous translation [m]. Shape (4, 4)."""
    out = np.eye(4)
    out[:3, 3] = (x, y, z)
    return out


def dh_transform(d: float, a: float, alpha: float, theta: float) -> np.ndarray:
    """Standard DH link transform ``prev_T_i = Rz(theta) Tz(d) Tx(a) Rx(alpha)``. Shape (4, 4)."""
    return rot_z(theta) @ translation(z=d) @ translation(x=a) @ rot_x(alpha)


def mdh_transform(a: float, alpha: float, d: float, theta: float) -> np.ndarray:
    """Modified (Craig) DH link transform ``prev_T_i = Rx(alpha) Tx(a) Rz(theta) Tz(d)``. Shape (4, 4)."""
    return rot_x(alpha) @ translation(x=a) @ rot_z(theta) @ translation(z=d)


@dataclass(frozen=True)
class ArmKinematics:
    """One arm's published kinematic chain, from its base frame to its flange."""

    name: str  # = the arm's name in robot.toml
    convention: str  # "dh" or "mdh"
    rows: tuple[tuple[float, float, float, float], ...]  # one per joint, base to tip (layout: module docstring)
    flange_site: str  # MJCF site at the published last frame

    @property
    def dof(self) -> int:
        return len(self.rows)

    def link_transforms(self, q: np.ndarray) -> list[np.ndarray]:
        """Each joint's ``prev_T_i`` at joint positions ``q`` (dof,) [rad]. A list of (4, 4)."""
        q = np.asarray(q, dtype=np.float64)
        if q.shape != (self.dof,):
            raise ValueError(f"arm '{self.name}' has {self.dof} joints, got q of shape {q.shape}")
        out = []
        for row, qi in zip(self.rows, q, strict=True):
            if self.convention == "dh":
                d, a, alpha, offset = row
                out.append(dh_transform(d, a, alpha, qi + offset))
            else:
                a, alpha, d, offset = row
                out.append(mdh_transform(a, alpha, d, qi + offset))
        return out

    def base_T_flange(self, q: np.ndarray) -> np.ndarray:
        """Forward kinematics: the flange frame in the base frame at ``q`` (dof,) [rad]. Shape (4, 4)."""
        out = np.eye(4)
        for link in self.link_transforms(q):
            out = out @ link
        return out


ARM = Schema({
    "name": Key("string", "= the arm's name in robot.toml"),
    "convention": Key("string", "dh: standard (d, a, alpha, theta offset); mdh: Craig's (a, alpha, d, theta offset)",
                      choices=CONVENTIONS),
    "rows": Key("rows", "one row per joint, base to tip [m] and [rad]", row=4, nonempty=True),
    "flange_site": Key("string", "MJCF site at the published last frame (tool flange)"),
})  # fmt: skip
KINEMATICS = Schema({"arms": Key("tables", "one per arm of robot.toml", nonempty=True, schema=ARM)})


def load_kinematics(folder: Path) -> tuple[ArmKinematics, ...] | None:
    """Read ``folder/kinematics.toml``; ``None`` when the robot has none.

    Raises:
        RobotDescriptionError: the file is invalid (one line per problem, naming the file, the table and the key).
    """
    path = Path(folder) / KINEMATICS_FILE
    if not path.is_file():
        return None
    raw = read_toml(path, RobotDescriptionError, f"{path}: no such file")
    arms = read_checked(raw, KINEMATICS, str(path), RobotDescriptionError)["arms"]
    return tuple(ArmKinematics(a["name"], a["convention"], a["rows"], a["flange_site"]) for a in arms)
