"""The Damiao frames against hand-computed bytes, and round trips."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from xr1cli.hardware.damiao import protocol as dm

DM4310 = dm.MOTOR_TYPES["DM4310"]  # PMAX 12.5 rad, VMAX 30 rad/s, TMAX 10 N·m


def test_mit_zero_command_bytes() -> None:
    # q: round(12.5 * 65535 / 25) = 32768 = 0x8000; dq, tau: round(30 * 4095 / 60) = 2048 = 0x800; kp = kd = 0
    data = dm.pack_mit(dm.MitCommand(0.0, 0.0, 0.0, 0.0, 0.0), DM4310)
    assert data == bytes.fromhex("80 00 80 00 00 00 08 00")


def test_mit_full_scale_bytes() -> None:
    assert dm.pack_mit(dm.MitCommand(12.5, 30.0, 500.0, 5.0, 10.0), DM4310) == b"\xff" * 8
    # q, dq, tau at their minimum (code 0), kp full scale 0xFFF, kd 0
    assert dm.pack_mit(dm.MitCommand(-12.5, -30.0, 500.0, 0.0, -10.0), DM4310) == bytes.fromhex(
        "00 00 00 0F FF 00 00 00"
    )


def test_mit_mixed_command_bytes() -> None:
    # q = 1.0: round(13.5 * 2621.4) = 35389 = 0x8A3D;  dq = -3: round(27 * 68.25) = 1843 = 0x733
    # kp = 50: round(50 * 8.19) = 410 = 0x19A;  kd = 1: 819 = 0x333;  tau = 2: round(12 * 204.75) = 2457 = 0x999
    data = dm.pack_mit(dm.MitCommand(1.0, -3.0, 50.0, 1.0, 2.0), DM4310)
    assert data == bytes.fromhex("8A 3D 73 31 9A 33 39 99")


def test_saturation_and_non_finite() -> None:
    assert dm.pack_mit(dm.MitCommand(100.0, 0, 0, 0, 0), DM4310)[:2] == b"\xff\xff"
    for bad in (math.nan, math.inf, -math.inf):
        with pytest.raises(ValueError, match="non-finite"):
            dm.pack_mit(dm.MitCommand(bad, 0, 0, 0, 0), DM4310)
        with pytest.raises(ValueError, match="non-finite"):
            dm.pack_mit(dm.MitCommand(0, 0, bad, 0, 0), DM4310)


def test_feedback_bytes() -> None:
    # D0 = state ENABLED (1) << 4 | id 1; q 0x8000; dq 0x800; tau 0x800; MOSFET 40 degC; rotor 45 degC
    fb = dm.unpack_feedback(bytes.fromhex("11 80 00 80 08 00 28 2D"), DM4310)
    assert fb.motor_id == 1 and fb.state is dm.MotorState.ENABLED
    assert fb.q == pytest.approx(25 / 65535 * 32768 - 12.5)
    assert fb.dq == pytest.approx(60 / 4095 * 2048 - 30)
    assert fb.tau == pytest.approx(20 / 4095 * 2048 - 10)
    assert (fb.t_mos, fb.t_rotor) == (40, 45)
    fault = dm.unpack_feedback(bytes.fromhex("D3 80 00 80 08 00 28 2D"), DM4310)
    assert fault.state is dm.MotorState.COMMUNICATION_LOST and fault.state.is_fault and fault.motor_id == 3
    with pytest.raises(ValueError, match="unknown motor state"):
        dm.unpack_feedback(bytes.fromhex("51 80 00 80 08 00 28 2D"), DM4310)
    with pytest.raises(ValueError, match="8 bytes"):
        dm.unpack_feedback(b"\x11\x80", DM4310)


def test_control_and_parameter_frames() -> None:
    assert dm.special(dm.Special.ENABLE) == bytes.fromhex("FF FF FF FF FF FF FF FC")
    assert dm.special(dm.Special.DISABLE)[-1] == 0xFD and dm.special(dm.Special.SET_ZERO)[-1] == 0xFE
    assert dm.special(dm.Special.CLEAR_FAULT)[-1] == 0xFB
    assert dm.parse_special(dm.special(dm.Special.SET_ZERO)) is dm.Special.SET_ZERO
    assert dm.parse_special(bytes(8)) is None
    assert dm.refresh(0x102) == bytes.fromhex("02 01 CC 00")
    assert dm.read_param(1, dm.Register.PMAX) == bytes.fromhex("01 00 33 15 00 00 00 00")
    assert dm.write_param(1, dm.Register.TIMEOUT, 2000) == bytes.fromhex("01 00 55 09 D0 07 00 00")
    assert dm.write_param(1, dm.Register.PMAX, 12.5) == bytes.fromhex("01 00 55 15 00 00 48 41")
    assert dm.save_params(1) == bytes.fromhex("01 00 AA 01 00 00 00 00")
    reply = dm.parse_param_reply(bytes.fromhex("01 00 33 15 00 00 48 41"))
    assert reply is not None and reply.value == 12.5 and reply.register == 21


limits = st.sampled_from(list(dm.MOTOR_TYPES.values()))


@given(limits, st.floats(-1, 1), st.floats(-1, 1), st.floats(0, 500), st.floats(0, 5), st.floats(-1, 1))
def test_mit_round_trip(lim: dm.MotorLimits, q: float, dq: float, kp: float, kd: float, tau: float) -> None:
    cmd = dm.MitCommand(q * lim.pmax, dq * lim.vmax, kp, kd, tau * lim.tmax)
    back = dm.unpack_mit(dm.pack_mit(cmd, lim), lim)
    assert back.q == pytest.approx(cmd.q, abs=lim.pmax / 65535 + 1e-9)  # half a code of 2*PMAX/65535
    assert back.dq == pytest.approx(cmd.dq, abs=lim.vmax / 4095 + 1e-9)
    assert back.kp == pytest.approx(kp, abs=500 / 8190 + 1e-9)
    assert back.kd == pytest.approx(kd, abs=5 / 8190 + 1e-9)
    assert back.tau == pytest.approx(cmd.tau, abs=lim.tmax / 4095 + 1e-9)


@given(limits, st.sampled_from(list(dm.MotorState)), st.integers(0, 15), st.floats(-1, 1), st.integers(0, 255))
def test_feedback_round_trip(lim: dm.MotorLimits, state: dm.MotorState, mid: int, x: float, temp: int) -> None:
    fb = dm.Feedback(mid, state, x * lim.pmax, x * lim.vmax, -x * lim.tmax, temp, 255 - temp)
    back = dm.unpack_feedback(dm.pack_feedback(fb, lim), lim)
    assert (back.motor_id, back.state, back.t_mos, back.t_rotor) == (mid, state, temp, 255 - temp)
    assert back.q == pytest.approx(fb.q, abs=lim.pmax / 65535 + 1e-9)
    assert back.tau == pytest.approx(fb.tau, abs=lim.tmax / 4095 + 1e-9)
