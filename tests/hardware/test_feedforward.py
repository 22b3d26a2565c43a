"""Gravity feed-forward: the torques match the model's gravity, pass the torque safety check, reach the bus in
the MIT frames, and make emulated motors (which carry the arm's whole weight) hold a pose that they sag from
without it."""

from __future__ import annotations

import time
from dataclasses import replace

import mujoco
import numpy as np
import pytest

from xr1cli.errors import HardwareError, SafetyError
from xr1cli.hardware.config import load_hardware, parse_hardware
from xr1cli.hardware.damiao import protocol as dm
from xr1cli.hardware.damiao.feedforward import FeedForward, limit_torques
from xr1cli.hardware.robot.backend import CanRobot, SafeState
from xr1cli.robots.description import load_robot

from .conftest import physics_for
from .test_bus_property import Sniffer


def _gravity_by_jacobians(model: mujoco.MjModel, qpos: np.ndarray, dofs: list[int]) -> np.ndarray:
    """tau_g = -sum_b J_com(b)^T m_b g: the same torques as qfrc_bias at rest, computed another way."""
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_forward(model, data)
    tau = np.zeros(model.nv)
    jacp = np.zeros((3, model.nv))
    for b in range(1, model.nbody):
        mujoco.mj_jacBodyCom(model, data, jacp, None, b)
        tau -= jacp.T @ (model.body_mass[b] * model.opt.gravity)
    return tau[dofs]


def test_gravity_torques_match_the_model_through_the_motor_map() -> None:
    d = load_robot("ur5e")
    hw = load_hardware(d)
    flipped = tuple(replace(m, direction=-1) if m.joint == "elbow" else m for m in hw.motors)
    ff = FeedForward(d, flipped, "gravity")
    rng = np.random.default_rng(0)
    dofs = [int(ff.model.jnt_dofadr[ff.model.joint(j).id]) for j in d.arms[0].joints]
    for _ in range(5):
        q = np.append(rng.uniform(-2.5, 2.5, 6), 0.5)  # 6 joints [rad] + the gripper command
        joint = ff.joint_torques(q, dq=rng.normal(size=7))  # gravity mode ignores the velocity
        qpos = ff.data.qpos.copy()
        np.testing.assert_allclose(joint[:6], _gravity_by_jacobians(ff.model, qpos, dofs), atol=1e-6)
        assert joint[6] == 0.0  # grippers get none
        motor = ff.motor_torques(q)
        np.testing.assert_allclose(motor[:6], joint[:6] * [1, 1, -1, 1, 1, 1])
    assert np.abs(ff.joint_torques(np.zeros(7))[1]) > 20  # the arm stretched out level weighs on the shoulder


def test_bias_mode_adds_velocity_terms() -> None:
    d = load_robot("ur5e")
    ff = FeedForward(d, load_hardware(d).motors, "bias")
    q, dq = np.array([0, -1.0, 1.0, 0, 0, 0, 0.0]), np.array([2.0, -1.0, 1.5, 0, 0, 0, 0])
    assert not np.allclose(ff.joint_torques(q, dq), ff.joint_torques(q, np.zeros(7)), atol=0.05)


def test_the_torque_check_refuses_non_finite_values_before_clipping() -> None:
    names = ["a", "b", "c"]
    np.testing.assert_allclose(limit_torques(np.array([30.0, -30.0, 1.0]), [10, 20, 5], names), [10, -20, 1])
    for bad in (np.nan, np.inf, -np.inf):
        with pytest.raises(SafetyError, match=r"motor 'b' is (nan|inf|-inf): refused"):
            limit_torques(np.array([1.0, bad, 1.0]), [10, 10, 10], names)


def test_hardware_toml_names_the_feedforward_modes(tiny, tmp_path) -> None:
    hw = load_hardware(tiny)
    assert hw.feedforward == "gravity"  # the default: every embodiment has a model
    text = (tiny.folder / "hardware.toml").read_text().replace("[control]", '[control]\nfeedforward = "magic"')
    import tomllib

    with pytest.raises(HardwareError, match=r"feedforward 'magic' is not one of gravity, bias, none"):
        parse_hardware(tomllib.loads(text), tiny, tmp_path / "hardware.toml")


def _hold_error(
    mode: str, settle: float = 1.0, window: float = 0.65, limits: dict[str, float] | None = None
) -> tuple[np.ndarray, list[dm.MitCommand], CanRobot]:
    """Connect the emulated ur5e (bare robot) and let it hold the pose it was enabled in; returns the mean offset
    |mean(q) - hold| per joint [rad] over ``window`` (about one period of its ringing) after ``settle`` [s], the
    MIT commands seen on the bus for shoulder_lift, and the robot.

    The mean, because the arm rings a little: it falls limp until the motors are enabled (as a real unbraked arm
    does), and kd is capped at 5 by the protocol (damping ratio ~0.2 on this arm's shoulder)."""
    d = load_robot("ur5e")
    hw = load_hardware(d)
    hw = replace(
        hw,
        feedforward=mode,
        feedback_timeout=1.0,
        bus=replace(hw.bus, channel=f"ff-{mode}-{time.monotonic_ns()}", reply_timeout=0.02, send_timeout=0.02),
        motors=tuple(replace(m, can_timeout=20_000, torque_limit=(limits or {}).get(m.joint)) for m in hw.motors),
    )
    with CanRobot(d, hw, emulate=True, cameras=()) as robot:
        sniffer = Sniffer(robot.bus_config.channel)
        try:
            home = robot._hold.copy()
            physics_for(robot.emulator, settle)
            samples: list[np.ndarray] = []
            physics_for(robot.emulator, window, lambda: samples.append(robot.observe().state(d)), period=0.01)
            assert robot.state is SafeState.HOLD, robot.reason
            error = np.abs(np.mean(samples, axis=0) - home)[:6]
            lift = robot.bus.status[1]
            frames = [
                dm.unpack_mit(bytes(m.data), lift.limits)
                for m in sniffer.frames()
                if m.arbitration_id == lift.config.can_id and dm.parse_special(bytes(m.data)) is None
            ]
        finally:
            sniffer.close()
    return error, frames, robot


def test_emulated_motors_hold_the_arm_with_gravity_feedforward_and_sag_without() -> None:
    held, frames, robot = _hold_error("gravity")
    assert held.max() < 0.02, held.round(4)  # the model's gravity is the plant's: no offset left for kp
    expected = robot._ff.motor_torques(robot._hold)[1]  # shoulder_lift's weight at the held pose [N·m]
    assert abs(expected) > 5 and frames
    quantum = 2 * robot.bus.status[1].limits.tmax / 4095
    settled = [f.tau for f in frames[-10:]]  # the last 0.1 s: about at the held pose
    assert all(abs(t - expected) < 1.0 + quantum for t in settled), (expected, settled)
    sagged, frames, _ = _hold_error("none")
    assert sagged[1] > 0.05, sagged.round(4)  # kp alone carries the weight: ~weight / kp = 18 / 200 rad
    assert frames and all(f.tau == pytest.approx(0.0, abs=0.03) for f in frames)


def test_a_non_finite_feedforward_disables_the_robot(tiny, tolerant_hw, emulator, monkeypatch) -> None:
    """A broken model (here: patched to answer NaN) must not reach the bus: the robot disables itself."""
    with CanRobot(tiny, tolerant_hw, emulator=emulator) as robot:
        assert robot._ff is not None and np.allclose(robot.feedforward, 0.0)  # vertical axes: no weight to carry
        monkeypatch.setattr(robot._ff, "motor_torques", lambda q, dq=None: np.full(3, np.nan))
        deadline = time.monotonic() + 2.0
        while robot.state is not SafeState.DISABLED and time.monotonic() < deadline:
            time.sleep(0.005)
        assert "feed-forward torque for motor 'shoulder' is nan" in robot.reason
        assert np.all(np.isfinite(robot.feedforward))
        deadline = time.monotonic() + 2.0
        while any(m.enabled for m in emulator.motors) and time.monotonic() < deadline:
            time.sleep(0.005)
        assert not any(m.enabled for m in emulator.motors)


def test_a_torque_limit_below_the_weight_clips_the_feedforward_on_the_bus() -> None:
    sagged, frames, robot = _hold_error("gravity", limits={"shoulder_lift": 8.0})
    weight = robot._ff.motor_torques(robot._hold)[1]
    assert weight < -12 and frames  # the shoulder needs more than the limit allows
    quantum = 2 * robot.bus.status[1].limits.tmax / 4095
    assert all(abs(f.tau) <= 8.0 + quantum for f in frames)
    assert all(f.tau == pytest.approx(-8.0, abs=quantum) for f in frames[-10:])  # clipped, not dropped
    assert sagged[1] > 0.5 * (abs(weight) - 8.0) / robot.hardware.motors[1].kp  # kp carries the rest
