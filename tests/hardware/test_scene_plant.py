"""The emulator behind a simulation scene: motors drive a SimRobot's own model/data (table and all)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from xr1cli.errors import NotAvailableError, UsageError
from xr1cli.hardware.backend import CanRobot, SafeState
from xr1cli.hardware.emulator import emulate_scene
from xr1cli.hardware.plant import MujocoPlant

from .conftest import physics_for

sim_backend = pytest.importorskip("xr1cli.sim.backend")


def test_plant_shares_the_scene(tiny, tiny_hw) -> None:
    sim = sim_backend.SimRobot(tiny, render=False)
    plant = MujocoPlant.from_sim(sim, tiny, tiny_hw)
    robot_alone = mujoco.MjModel.from_xml_path(str(tiny.mjcf))
    assert plant.model is sim.model and plant.data is sim.data
    assert sim.model.ngeom > robot_alone.ngeom  # the scene adds floor and table


def test_emulated_motors_drive_the_scene(tiny, tolerant_hw) -> None:
    sim = sim_backend.SimRobot(tiny, render=False)
    with sim:
        sim.reset(0)
        emulator = emulate_scene(sim, tolerant_hw)
        try:
            assert emulator.channel != tolerant_hw.bus.channel  # CanRobot takes the emulator's bus
            with CanRobot(tiny, tolerant_hw, emulator=emulator) as robot:
                shoulder = sim.model.joint("shoulder").qposadr[0]
                physics_for(emulator, 0.75, lambda: robot.act(np.array([0.7, -0.2, 0.0])), robot.control_period / 2)
                assert robot.state is SafeState.RUNNING, robot.reason
                with emulator.plant.lock:
                    assert sim.data.qpos[shoulder] == pytest.approx(0.7, abs=0.1)  # the scene's own data moved
                assert robot.observe().images["front"].shape == (96, 96, 3)  # rendered from the scene
        finally:
            emulator.stop()


def test_emulated_task_scene_resets_and_scores(tiny, tolerant_hw) -> None:
    """`emulate=True, task=...`: what `xr1 deploy --backend can` needs to evaluate a policy on emulated motors."""
    with CanRobot(tiny, tolerant_hw, emulate=True, task="pick_place") as robot:
        home = robot.reset(0).state(tiny)
        assert robot.instruction and robot.max_steps > 0 and robot.success() is False
        physics_for(robot.emulator, 0.75, lambda: robot.act(home + np.array([0.3, 0.3, 0.5])), robot.control_period)
        moved = robot.observe().state(tiny)
        assert np.abs(moved - home)[:2].min() > 0.1
        again = robot.reset(1).state(tiny)  # the scene teleports home; the motors hold it, nothing trips
        assert np.allclose(again[:2], home[:2], atol=0.02) and robot.state is SafeState.HOLD
        physics_for(robot.emulator, 0.1)
        assert np.allclose(robot.observe().state(tiny)[:2], home[:2], atol=0.03)
        assert robot.state is SafeState.HOLD, robot.reason


def test_task_needs_emulation(tiny, tiny_hw) -> None:
    with pytest.raises(UsageError, match="task= needs emulate=True"):
        CanRobot(tiny, tiny_hw, task="pick_place")
    with pytest.raises(NotAvailableError, match="emulated task scene"):
        CanRobot(tiny, tiny_hw).success()
