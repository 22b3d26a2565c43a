"""The emulator behind a simulation scene: motors drive a SimRobot's own model/data (table and all)."""

from __future__ import annotations

import contextlib

import mujoco
import numpy as np
import pytest

from xr1cli.errors import HardwareError, NotAvailableError
from xr1cli.hardware.config import load_hardware
from xr1cli.hardware.emulation.emulated_scene import EmulatedScene
from xr1cli.hardware.emulation.plant import MujocoPlant
from xr1cli.hardware.emulation.robots import emulate_scene
from xr1cli.hardware.emulation.scene_control import SceneOracle
from xr1cli.hardware.robot.backend import REPOSITION_TOLERANCE, CanRobot, SafeState
from xr1cli.robots.description import load_robot

from .conftest import physics_for

sim_backend = pytest.importorskip("xr1cli.sim.backend")


@contextlib.contextmanager
def _emulated(description, hw, task: str):
    """A task world behind in-process emulated motors, its side channel, and the CAN robot on them (connected)."""
    with sim_backend.SimRobot(description, task=task, render=False) as world:
        world.reset(None)
        emulator = emulate_scene(world, hw)
        oracle = SceneOracle(world, emulator)
        try:
            with CanRobot(description, hw, emulator=emulator) as robot:
                yield robot, emulator, oracle
        finally:
            oracle.close()
            emulator.stop()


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
    """An EmulatedScene on the in-process emulator: what `xr1 deploy --backend can --emulate` evaluates on."""
    with _emulated(tiny, tolerant_hw, "pick_place") as (robot, emulator, oracle):
        scene = EmulatedScene(robot, oracle, "pick_place")
        episode = scene.reset(0)
        home = robot.observe().state(tiny)
        assert episode.instruction and episode.max_steps > 0 and scene.success() is False
        assert set(episode.keypoints) and scene.model.nbody > 0
        physics_for(emulator, 0.75, lambda: robot.act(home + np.array([0.3, 0.3, 0.5])), robot.control_period)
        moved = robot.observe().state(tiny)
        assert np.abs(moved - home)[:2].min() > 0.1
        scene.reset(1)  # the scene teleports home; the motors hold it, nothing trips
        again = robot.observe().state(tiny)
        assert np.allclose(again[:2], home[:2], atol=REPOSITION_TOLERANCE) and robot.state is SafeState.HOLD
        physics_for(emulator, 0.1)
        assert np.allclose(robot.observe().state(tiny)[:2], home[:2], atol=0.03)
        assert robot.state is SafeState.HOLD, robot.reason
        with pytest.raises(HardwareError, match="emulates 'tiny_arm', not 'ur5e'"):
            EmulatedScene(CanRobot(load_robot("ur5e")), oracle, "pick_place")


def test_the_first_observation_after_a_reset_is_at_the_reset_pose() -> None:
    """Piper arms (agilex_dual): after the arms moved, a reset's first observation is the new seed's pose, not
    feedback the arms sent before the teleport (0.18-0.36 rad off before the fix; an expert planned from it)."""
    from dataclasses import replace

    magic = load_robot("agilex_dual")
    hw = replace(load_hardware(magic), stream_timeout=1.0, feedback_timeout=1.0)
    poses = {}
    with sim_backend.SimRobot(magic, task="press_button", render=False) as sim:
        for seed in (1, 2):
            poses[seed] = sim.reset(seed).state(magic)
    joints = ~np.char.endswith(np.array(magic.action_names), "gripper")
    with _emulated(magic, hw, "press_button") as (robot, emulator, oracle):
        scene = EmulatedScene(robot, oracle, "press_button")
        for seed in (1, 2):
            scene.reset(seed)
            first = robot.observe().state(magic)
            assert np.abs(first - poses[seed])[joints].max() <= REPOSITION_TOLERANCE, seed
            far = np.clip(first + 0.3, robot.action_space.low, robot.action_space.high)
            physics_for(emulator, 0.5, lambda far=far: robot.act(far), robot.control_period)
            assert np.abs(robot.observe().state(magic) - first)[joints].max() > 0.1  # it did move away


def test_feedback_that_pauses_after_a_reset_is_not_a_silent_arm() -> None:
    """An emulator in another process may send nothing for a while after its scene reset (it recompiles, settles):
    at the shipped 50 ms feedback timeout the robot waits for the feedback, paused, instead of tripping."""
    import threading
    from dataclasses import replace

    magic = load_robot("agilex_dual")
    hw = replace(load_hardware(magic), stream_timeout=1.0)  # the shipped feedback_timeout (0.05 s) stays
    assert hw.feedback_timeout == 0.05
    with _emulated(magic, hw, "press_button") as (robot, emulator, oracle):
        faults = [arm.faults for arm in emulator.arms.values()]

        def reset_then_silence():
            joints = oracle.call("reset", seed=1)["joints"]
            for f in faults:
                f.drop = 1.0  # feedback stops for 0.2 s, four feedback timeouts
            threading.Timer(0.2, lambda: [setattr(f, "drop", 0.0) for f in faults]).start()
            return np.asarray(joints)

        obs = robot.reposition(reset_then_silence)
        assert robot.state is SafeState.HOLD, robot.reason
        assert not obs.stale


def test_a_can_robot_cannot_reset_the_world(tiny, tiny_hw) -> None:
    """Only a scene can: a CAN robot is motors and cameras."""
    with CanRobot(tiny, tiny_hw, emulate=True) as robot, pytest.raises(NotAvailableError, match="cannot reset"):
        robot.reset(0)
