"""Episode metadata: what was recorded, by which embodiment, for which task, and how it ended."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from typing import Any

from xr1cli.data import schemas
from xr1cli.errors import DataError, RobotDescriptionError, UsageError

CAMERA_ROLES = ("external", "wrist")


@dataclass(frozen=True)
class EpisodeMeta:
    """The ``xr1.episode`` record plus, once read back, the ``xr1.episode.result`` outcome.

    ``state_names``/``action_names`` may be empty for human video (no state, no actions). ``camera_roles``
    ("external" | "wrist", one per camera) is filled from the robot description when left empty.
    """

    embodiment: str
    task: str
    instruction: str
    seed: int
    fps: float  # frames per second; frame i has timestamp i / fps [s]
    source: str  # scripted | teleop | policy | human-video | imported | correction
    cameras: tuple[str, ...]
    state_names: tuple[str, ...] = ()
    action_names: tuple[str, ...] = ()
    camera_roles: tuple[str, ...] = ()
    format_version: int = schemas.FORMAT_VERSION
    # -- the outcome, known after finish() ------------------------------------------------------------
    success: bool | None = None
    n_frames: int = 0
    note: str = ""
    extra: dict[str, str] = field(default_factory=dict, compare=False)  # unknown fields of the record, kept

    @property
    def is_human_video(self) -> bool:
        return self.source == schemas.HUMAN_VIDEO

    @property
    def duration(self) -> float:
        """[s]"""
        return self.n_frames / self.fps if self.fps > 0 else 0.0

    def role(self, camera: str) -> str:
        return self.camera_roles[self.cameras.index(camera)]

    def check(self, where: str) -> EpisodeMeta:
        """Validate the fields; return a copy with ``camera_roles`` resolved. Raises DataError naming ``where``."""
        if self.source not in schemas.SOURCES:
            raise DataError(f"{where}: unknown source '{self.source}'. Valid: {', '.join(schemas.SOURCES)}")
        if not (math.isfinite(self.fps) and self.fps > 0):
            raise DataError(f"{where}: fps must be positive, got {self.fps}")
        if not self.cameras:
            raise DataError(f"{where}: an episode needs at least one camera")
        if len(set(self.cameras)) != len(self.cameras) or any(not c or "/" in c for c in self.cameras):
            raise DataError(f"{where}: camera names must be unique, non-empty and without '/': {self.cameras}")
        if self.is_human_video and (self.state_names or self.action_names):
            raise DataError(f"{where}: a human-video episode has no state or action names")
        if not self.is_human_video and not (self.state_names and self.action_names):
            raise DataError(f"{where}: a robot episode needs state_names and action_names")
        roles = self.camera_roles or default_camera_roles(self.embodiment, self.cameras)
        if len(roles) != len(self.cameras) or any(r not in CAMERA_ROLES for r in roles):
            raise DataError(f"{where}: camera_roles must give one of {', '.join(CAMERA_ROLES)} per camera")
        return replace(self, camera_roles=tuple(roles))

    def start_record(self) -> dict[str, str]:
        fields = asdict(self)
        for key in ("success", "n_frames", "note", "extra"):
            fields.pop(key)
        return {**self.extra, **schemas.encode_meta(fields)}

    def result_record(self) -> dict[str, str]:
        return {"success": str(bool(self.success)).lower(), "n_frames": str(self.n_frames), "note": self.note}

    @classmethod
    def from_records(cls, start: dict[str, str], result: dict[str, str] | None) -> EpisodeMeta:
        """Parse the two metadata records (result may be missing: an unfinished episode)."""
        fields: dict[str, Any] = schemas.decode_meta(start)
        extra = {k: v for k, v in start.items() if k not in fields and k not in _KNOWN}
        if result is not None:
            fields |= schemas.decode_result(result)
        return cls(**fields, extra=extra)


_KNOWN = {f for f in EpisodeMeta.__dataclass_fields__}


def default_camera_roles(embodiment: str, cameras: tuple[str, ...]) -> tuple[str, ...]:
    """Roles from the robot description where it is known; otherwise cameras named '*wrist*' are wrist cameras."""
    from xr1cli.robots.description import load_robot, robot_names

    if embodiment in robot_names():
        try:
            desc = load_robot(embodiment)
            known = {c.name: c.role for c in desc.cameras}
            if all(c in known for c in cameras):
                return tuple(known[c] for c in cameras)
        except (RobotDescriptionError, UsageError):
            pass
    return tuple("wrist" if "wrist" in c else "external" for c in cameras)
