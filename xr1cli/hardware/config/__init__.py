"""``robots/<name>/hardware.toml``: the schema (:mod:`~.schema`), its strict reading (:mod:`~.parse`, with
:mod:`~.tables` and :mod:`~.leaders`) and a starting file (:mod:`~.template`).

The names a caller needs are here: ``from xr1cli.hardware.config import load_hardware``.
"""

from xr1cli.hardware.config.parse import load_hardware, parse_hardware
from xr1cli.hardware.config.schema import (
    BUS_KEYS,
    CAMERA_KEYS,
    CONTROL_KEYS,
    DEFAULT_DRIVER,
    FEEDFORWARD,
    INTERFACES,
    LEADER_KEYS,
    MOTOR_KEYS,
    TOP_KEYS,
    BusConfig,
    CameraConfig,
    HardwareDescription,
    LeaderConfig,
    MotorConfig,
)
from xr1cli.hardware.config.template import hardware_template

__all__ = [
    "BUS_KEYS", "CAMERA_KEYS", "CONTROL_KEYS", "DEFAULT_DRIVER", "FEEDFORWARD", "INTERFACES", "LEADER_KEYS",
    "MOTOR_KEYS", "TOP_KEYS", "BusConfig", "CameraConfig", "HardwareDescription", "LeaderConfig", "MotorConfig",
    "hardware_template", "load_hardware", "parse_hardware",
]  # fmt: skip
