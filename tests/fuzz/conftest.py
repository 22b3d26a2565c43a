"""The hardware fixtures (tiny_arm and an emulator on a private virtual channel) for the CAN fuzz tests."""

from tests.hardware.conftest import emulator, tiny, tiny_hw, tolerant_hw  # noqa: F401
