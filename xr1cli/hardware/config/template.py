"""A starting ``hardware.toml`` for a robot (``xr1 hw template``): one Damiao motor per joint and gripper."""

from __future__ import annotations

from xr1cli.robots.description import RobotDescription


def hardware_template(description: RobotDescription) -> str:
    """A starting ``hardware.toml`` for a robot: one Damiao motor per joint and gripper, ids in action order.

    Motor types are a guess by position in the arm (base half DM8009, wrist half DM4340, grippers DM4310);
    edit them, the ids, directions and zero offsets to match the wiring before connecting real motors.
    """
    names = list(description.action_names)
    master_shift = 0x10 if len(names) <= 0x10 else 0x100
    lines = [
        f"# Motor map of robot '{description.name}' (format: docs/hardware.md). Check every id against the wiring.",
        "[bus]",
        'interface = "socketcan"   # socketcan | pcan | slcan | serial | virtual | ...; `xr1 hw --interface` overrides',
        'channel = "can0"          # slcan over a USB adapter: "/dev/ttyACM0"; the emulator: "socket://127.0.0.1:PORT"',
        "bitrate = 1000000",
        "send_timeout = 0.005      # [s]",
        "reply_timeout = 0.008     # [s] per command cycle",
        "",
        "[control]",
        "servo_hz = 100.0          # [Hz] command + feedback cycles",
        "max_step = 0.2            # [rad] per action (gripper: normalized)",
        "feedback_timeout = 0.05   # [s] a silent motor disables the robot",
        "command_timeout = 0.25    # [s] no action: hold position",
        'feedforward = "gravity"   # gravity | bias | none: tau_ff from the MJCF at the measured state',
        "",
        "[defaults]",
        "can_timeout = 2000        # motor watchdog [50 us units] = 0.1 s",
        "",
    ]
    can_id = 1
    for arm in description.arms:
        for k, joint in enumerate(arm.joints):
            big = k < (arm.dof + 1) // 2
            # gravity rides on the feed-forward: kp is tracking stiffness; kd 5 is the protocol's maximum
            kind, kp, kd = ("DM8009", 200.0, 5.0) if big else ("DM4340", 100.0, 3.0)
            lines += [
                "[[motors]]",
                f'joint = "{joint}"',
                f"can_id = 0x{can_id:02X}",
                f"master_id = 0x{can_id + master_shift:02X}",
                f'motor_type = "{kind}"',
                "direction = 1",
                "zero_offset = 0.0",
                f"kp = {kp}",
                f"kd = {kd}",
                "",
            ]
            can_id += 1
        lines += [
            "[[motors]]",
            f'joint = "{arm.name}_gripper"',
            f"can_id = 0x{can_id:02X}",
            f"master_id = 0x{can_id + master_shift:02X}",
            'motor_type = "DM4310"',
            "gripper_open = 0.0        # [rad] motor position when open",
            "gripper_closed = 1.0      # [rad] motor position when closed",
            "kp = 5.0",
            "kd = 0.2",
            "",
        ]
        can_id += 1
    return "\n".join(lines)
