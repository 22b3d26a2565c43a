"""One emulated Damiao motor: registers, enable state, encoder zero, the CAN-timeout watchdog, frame handling.

Pure logic: it gets frames and the current physical state and returns reply payloads and the law to apply.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from xr1cli.hardware.config import MotorConfig
from xr1cli.hardware.damiao import protocol as dm


@dataclass
class EmulatedMotor:
    config: MotorConfig
    registers: dict[int, float | int] = field(default_factory=dict)
    enabled: bool = False
    fault: dm.MotorState | None = None  # latched protection state (0x8..0xE) until cleared with 0xFB
    command: dm.MitCommand | None = None
    last_command: float = 0.0  # [s] time.monotonic() of the last command or enable
    encoder_zero: float = 0.0  # [rad] raw position reported as 0 (set by "set zero")
    t_mos: int = 35  # [degC]
    t_rotor: int = 32  # [degC]

    def __post_init__(self) -> None:
        lim = self.config.expected_limits
        self.registers = {
            dm.Register.MST_ID: self.config.master_id,
            dm.Register.ESC_ID: self.config.can_id,
            dm.Register.TIMEOUT: self.config.can_timeout,
            dm.Register.CTRL_MODE: 1,
            dm.Register.PMAX: lim.pmax,
            dm.Register.VMAX: lim.vmax,
            dm.Register.TMAX: lim.tmax,
            **self.registers,
        }

    @property
    def limits(self) -> dm.MotorLimits:
        r = self.registers
        return dm.MotorLimits(float(r[dm.Register.PMAX]), float(r[dm.Register.VMAX]), float(r[dm.Register.TMAX]))

    @property
    def state(self) -> dm.MotorState:
        if self.fault is not None:
            return self.fault
        return dm.MotorState.ENABLED if self.enabled else dm.MotorState.DISABLED

    @property
    def driving(self) -> bool:
        return self.enabled and self.fault is None and self.command is not None

    def law(self) -> tuple[float, float, float, float, float]:
        """(kp, kd, q_des, dq_des, tau_ff) in raw motor coordinates; zeros = no torque."""
        if not self.driving:
            return 0.0, 0.0, 0.0, 0.0, 0.0
        c = self.command
        assert c is not None
        return c.kp, c.kd, c.q + self.encoder_zero, c.dq, c.tau

    def feedback(self, raw_q: float, dq: float, tau: float, motor_id: int | None = None) -> bytes:
        fb = dm.Feedback(
            motor_id=self.config.can_id if motor_id is None else motor_id,
            state=self.state,
            q=raw_q - self.encoder_zero,
            dq=dq,
            tau=tau,
            t_mos=self.t_mos,
            t_rotor=self.t_rotor,
        )
        return dm.pack_feedback(fb, self.limits)

    def watchdog(self, now: float) -> None:
        """Enter COMMUNICATION_LOST when enabled and commands stopped for longer than the TIMEOUT register."""
        timeout = int(self.registers[dm.Register.TIMEOUT]) * dm.TIMEOUT_UNIT
        if self.enabled and self.fault is None and timeout > 0 and now - self.last_command > timeout:
            self.fault = dm.MotorState.COMMUNICATION_LOST
            self.command = None

    def on_command(self, data: bytes, now: float, raw_q: float) -> bool:
        """A frame on the motor's CAN id. Returns whether the motor answers with feedback."""
        kind = dm.parse_special(data)
        if kind is dm.Special.ENABLE:
            self.enabled, self.last_command, self.command = True, now, None
        elif kind is dm.Special.DISABLE:
            self.enabled, self.command = False, None
        elif kind is dm.Special.SET_ZERO:
            self.encoder_zero = raw_q
            self.command = None
        elif kind is dm.Special.CLEAR_FAULT:
            self.fault, self.command, self.enabled = None, None, False  # cleared motors come back disabled
        elif len(data) == 8:
            if self.enabled and self.fault is None:
                self.command = dm.unpack_mit(data, self.limits)
                self.last_command = now
        else:
            return False  # a malformed command: a real motor ignores it
        return True

    def on_param(self, op: dm.ParamOp, register: int, raw: bytes) -> bytes | None:
        """A frame on 0x7FF addressed to this motor; returns the reply payload (on the master id) if any."""
        can_id = self.config.can_id
        head = bytes([can_id & 0xFF, can_id >> 8, op, register])
        if op is dm.ParamOp.READ:
            if register not in self.registers:
                return None
            return head + dm.encode_register(register, self.registers[register])
        if op is dm.ParamOp.WRITE:
            if register in (dm.Register.MST_ID, dm.Register.ESC_ID):
                return None  # re-addressing is not emulated
            self.registers[register] = dm.decode_register(register, raw)
            return head + raw
        return None  # SAVE: stored silently; REFRESH is answered with feedback by the caller
