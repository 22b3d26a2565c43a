"""`xr1 hw`: CAN hardware tools — scan, check, zero, emulate, template (Damiao motors; `check` also Piper arms)."""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import typer

from xr1cli.cli.common import console, group, shared_options
from xr1cli.cli.helptext import examples
from xr1cli.errors import HardwareError, UsageError

ROBOT = typer.Option(..., "--robot", "-r", help="Robot name (see `xr1 robots list`) or folder.")
INTERFACE = typer.Option(
    None, "--interface", metavar="NAME", help="python-can interface: socketcan, pcan, slcan, serial, virtual, ..."
)
CHANNEL = typer.Option(None, "--channel", help="Bus channel: can0, /dev/ttyACM0, socket://127.0.0.1:PORT, ...")
BITRATE = typer.Option(None, "--bitrate", show_default="hardware.toml's", help="Bus bitrate [bit/s].")
HARDWARE = typer.Option(None, "--hardware", show_default="the robot folder's", help="A hardware.toml.")
EMULATED = "xr1 hw emulate --robot franka_dual --slcan-port 7000"  # the emulator the examples talk to
ON_EMULATOR = "--interface slcan --channel socket://127.0.0.1:7000"


@dataclasses.dataclass(frozen=True)
class BusOptions:
    """Where the motors are: --interface, --channel, --bitrate (over hardware.toml's bus) and --hardware."""

    interface: str | None = None
    channel: str | None = None
    bitrate: int | None = None
    hardware: Path | None = None


with_bus_options = shared_options(
    "bus_options",
    BusOptions,
    {"interface": (str, INTERFACE), "channel": (str, CHANNEL), "bitrate": (int, BITRATE), "hardware": (Path, HARDWARE)},
)
"""Append the `BusOptions` to a command's own options; the command gets them as its `bus_options` argument."""


def _load(robot: str, options: BusOptions):  # noqa: ANN202
    from xr1cli.hardware.config import INTERFACES, load_hardware
    from xr1cli.robots.description import load_robot

    if options.interface is not None and options.interface not in INTERFACES:
        from xr1cli.errors import unknown_choice

        raise unknown_choice("CAN interface", options.interface, INTERFACES)
    description = load_robot(robot)
    hw = load_hardware(description, options.hardware)
    bus = hw.bus.with_overrides(interface=options.interface, channel=options.channel, bitrate=options.bitrate)
    return description, hw, bus


def _damiao_only(robot: str, command: str) -> None:
    """`xr1 hw scan|zero|template` speak the Damiao protocol: a robot with no Damiao motor gets one line."""
    from xr1cli.hardware.config import load_hardware
    from xr1cli.robots.description import load_robot

    hw = load_hardware(load_robot(robot))
    if not hw.motors:
        arms = ", ".join(p.arm for p in hw.piper_arms)
        raise HardwareError(
            f"`xr1 hw {command}` is for Damiao motors; robot '{hw.robot}' has Piper arms ({arms}): "
            "use `xr1 hw check` to read their status"
        )


def _check_pipers(robot: str, options: BusOptions) -> list[str]:
    """Read each Piper arm's status, print the table; the problems, one line each."""
    from xr1cli.hardware.config import load_hardware
    from xr1cli.hardware.piper.bench import piper_check
    from xr1cli.robots.description import load_robot

    description = load_robot(robot)
    hw = load_hardware(description, options.hardware)
    if options.channel is not None and len(hw.piper_arms) > 1:
        raise UsageError(f"robot '{robot}' has {len(hw.piper_arms)} buses: set their channels in a hardware.toml")
    reports = []
    for arm in hw.piper_arms:
        bus = arm.bus.with_overrides(interface=options.interface, channel=options.channel)
        reports.append(piper_check(description, arm, bus))
    _print_pipers(reports)
    return [f"arm '{r.arm.arm}': {'; '.join(r.problems)}" for r in reports if r.problems]


def _validate(robot: str | None, options: BusOptions) -> str:
    """Read and validate a hardware.toml, opening no bus: the one-line summary of what it describes. The robot is
    ``robot``, or the one whose folder holds the file."""
    from xr1cli.hardware.config import load_hardware
    from xr1cli.hardware.config.summary import summary
    from xr1cli.robots.description import load_robot

    path = options.hardware
    if path is not None and not path.is_file():
        raise HardwareError(f"{path}: no such file")
    if robot is None:
        assert path is not None
        if not (path.parent / "robot.toml").is_file():
            raise UsageError(
                f"{path}: no robot.toml beside it to check it against; name the robot: "
                f"xr1 hw check --robot NAME --hardware {path} --offline"
            )
        robot = str(path.parent)
    description = load_robot(robot)
    return summary(description, load_hardware(description, path))


def _scan(robot: str, options: BusOptions) -> list:
    """Scan the robot's motors and print the table; the reports."""
    from xr1cli.hardware.damiao.bench import scan

    description, hw_desc, bus = _load(robot, options)
    reports = scan(description, hw_desc, bus)
    if bus.interface == "virtual" and not any(r.answered for r in reports):
        raise HardwareError(virtual_hint(robot, len(reports), bus.channel))
    _print(reports, bus)
    return reports


def virtual_hint(robot: str, n: int, channel: str) -> str:
    """python-can's virtual bus exists inside one process: from a CLI process of its own, nothing is on it."""
    return (
        f"{n} of {n} motors did not answer on virtual:{channel} — a virtual bus only reaches the same process, and "
        f"this one runs no emulator: start `xr1 hw emulate --robot {robot}` and pass the `--interface slcan "
        "--channel socket://127.0.0.1:PORT` it prints, or use --emulate (`xr1 deploy --backend can --emulate`: "
        "emulated motors in-process)"
    )


def register(app: typer.Typer) -> None:
    hw = group("CAN motor tools: scan, check, zero, emulate, template.")

    @hw.command(
        help="List which motors of the robot's hardware.toml answer on the bus.",
        epilog=examples(
            (
                "The motors on the CAN interface can0",
                "xr1 hw scan --robot franka_dual --interface socketcan --channel can0",
            ),
            (f"The motors of `{EMULATED}`", f"xr1 hw scan --robot franka_dual {ON_EMULATOR}"),
        ),
    )
    @with_bus_options
    def scan(
        robot: str = ROBOT,
        bus_options: BusOptions = BusOptions(),
    ) -> None:
        _damiao_only(robot, "scan")
        reports = _scan(robot, bus_options)
        missing = [r.motor.joint for r in reports if not r.answered]
        if missing:
            raise HardwareError(f"{len(missing)} of {len(reports)} motors did not answer: {', '.join(missing)}")

    @hw.command(
        help="Check every motor: answers, position within limits, temperatures, faults, PMAX/VMAX/TMAX "
        "(a Piper arm: its status, joints, temperatures, voltage and faults, listened to). With --hardware FILE "
        "alone (or --offline): only validate the file, opening no bus.",
        epilog=examples(
            ("Before a first deploy: every motor of the robot's hardware.toml", "xr1 hw check --robot franka_dual"),
            (f"The motors of `{EMULATED}`", f"xr1 hw check --robot franka_dual {ON_EMULATOR}"),
            (
                "Validate a hardware.toml in a robot folder, no bus opened",
                "xr1 hw check --hardware robots/ur5e/hardware.toml",
            ),
        ),
    )
    @with_bus_options
    def check(
        robot: str | None = typer.Option(
            None, "--robot", "-r", show_default=False, help="Robot name (see `xr1 robots list`) or folder."
        ),
        offline: bool = typer.Option(
            False, "--offline", help="Only validate the hardware.toml (--hardware, or the robot's); open no bus."
        ),
        bus_options: BusOptions = BusOptions(),
    ) -> None:
        from xr1cli.hardware.config import load_hardware
        from xr1cli.robots.description import load_robot

        if robot is None and bus_options.hardware is None:
            raise UsageError("name the robot (--robot NAME) or the file to validate (--hardware FILE)")
        if robot is None or offline:
            console.print(_validate(robot, bus_options))
            return
        hw_desc = load_hardware(load_robot(robot), bus_options.hardware)
        bad, checked = [], []
        if hw_desc.motors:
            reports = _scan(robot, bus_options)
            bad += [f"{r.motor.joint}: {'; '.join(r.problems)}" for r in reports if r.problems]
            checked.append(f"{len(reports)} motors")
        if hw_desc.piper_arms:
            bad += _check_pipers(robot, bus_options)
            checked.append(f"{len(hw_desc.piper_arms)} Piper arms")
        if bad:
            what = "motor(s)" if not hw_desc.piper_arms else "check(s)"
            raise HardwareError(
                f"{len(bad)} {what} failed the check — {bad[0]}" + (" (and more above)" if len(bad) > 1 else "")
            )
        console.print(f"all {' and '.join(checked)} OK")

    @hw.command(
        help="Make the present position of motors their zero (motors are disabled first).",
        epilog=examples(
            (
                "Two joints, held at their zero pose",
                "xr1 hw zero --robot ur5e --joint shoulder_pan --joint elbow --yes",
            ),
            ("Every motor", "xr1 hw zero --robot ur5e --all --yes"),
        ),
    )
    @with_bus_options
    def zero(
        robot: str = ROBOT,
        joint: list[str] = typer.Option(
            [], "--joint", "-j", metavar="NAME", show_default=False, help="Joint (or ARM_gripper) to zero; repeatable."
        ),
        all_motors: bool = typer.Option(False, "--all", help="Zero every motor."),
        yes: bool = typer.Option(False, "--yes", help="Confirm: zeroing changes every later position reading."),
        bus_options: BusOptions = BusOptions(),
    ) -> None:
        from xr1cli.hardware.damiao.bench import set_zero

        _damiao_only(robot, "zero")
        _, hw_desc, bus = _load(robot, bus_options)
        joints = [m.joint for m in hw_desc.motors] if all_motors else joint
        if not yes:
            raise UsageError(f"zeroing {', '.join(joints) or 'motors'} changes their calibration: add --yes to confirm")
        for name, q in set_zero(hw_desc, bus, joints).items():
            console.print(f"{name}: zeroed (reads {q:+.4f} rad)")

    @hw.command(
        help="Run emulated motors (MuJoCo behind them) on an emulated SLCAN adapter until Ctrl-C.",
        epilog=examples(
            ("Motors for `xr1 hw scan|check` (it prints the --interface and --channel to pass)", EMULATED),
            (
                "A task's scene behind the motors, for `xr1 deploy --backend can` in another process",
                "xr1 hw emulate --robot ur5e --task press_button --slcan-port 7000 --control-port 7001",
            ),
            ("Two emulated Piper arms for ten minutes", "xr1 hw emulate --robot agilex_dual --seconds 600"),
        ),
    )
    def emulate(
        robot: str = ROBOT,
        slcan_port: int = typer.Option(
            0, "--slcan-port", min=0, max=65535, help="Loopback TCP port; 0 picks a free one."
        ),
        task: str | None = typer.Option(
            None, "--task", help="Emulate this task's scene behind the motors (for `xr1 deploy --backend can`)."
        ),
        control_port: int = typer.Option(
            0,
            "--control-port",
            min=0,
            max=65535,
            help="With --task: loopback port of the emulator-only side channel (reset to a seed, success, cameras); "
            "0 picks a free one.",
        ),
        seconds: float | None = typer.Option(
            None, "--seconds", show_default="until Ctrl-C", help="Stop after this long [s]."
        ),
        hardware: Path | None = HARDWARE,
    ) -> None:
        import contextlib

        from xr1cli.hardware.config import load_hardware
        from xr1cli.hardware.emulation.damiao_emulator import Emulator
        from xr1cli.hardware.emulation.plant import MujocoPlant
        from xr1cli.robots.description import load_robot

        description = load_robot(robot)
        hw_desc = load_hardware(description, hardware)
        with contextlib.ExitStack() as stack:
            plant, sim = None, None
            if task is not None:
                from xr1cli.sim.backend import SimRobot

                sim = stack.enter_context(SimRobot(description, task=task, render=False))
                sim.reset(None)
                plant = MujocoPlant.from_sim(sim, description, hw_desc)
            scene = f" in the '{task}' scene" if task else ""
            if hw_desc.piper_arms:
                from xr1cli.hardware.emulation.piper_station import PiperStation

                if hw_desc.motors:
                    raise HardwareError(f"robot '{robot}' mixes Damiao and Piper arms: the emulators serve one kind")
                emulator = stack.enter_context(PiperStation(description, hw_desc, plant=plant))
                for arm, url in emulator.start_slcan().items():
                    console.print(
                        f"emulating Piper arm '{arm}' of '{description.name}'{scene} on {url}: in a hardware.toml, "
                        f'its [arms.bus] interface = "slcan", channel = "{url}"',
                        markup=False,
                        highlight=False,
                        soft_wrap=True,
                    )
            else:
                emulator = stack.enter_context(Emulator(description, hw_desc, plant=plant))
                url = emulator.start_slcan(slcan_port)
                console.print(
                    f"emulating {len(emulator.motors)} motors of '{description.name}'{scene} on {url}",
                    highlight=False,
                    soft_wrap=True,
                )
                console.print(f"connect with: --interface slcan --channel {url}", highlight=False, soft_wrap=True)
            if sim is not None:
                from xr1cli.hardware.emulation.scene_control import SceneServer

                server = SceneServer(sim, emulator, control_port)
                stack.callback(server.close)
                console.print(
                    f"emulator control (reset/success/cameras; emulator only): --emulator-control {server.address}",
                    highlight=False,
                    soft_wrap=True,
                )
            console.file.flush()
            deadline = None if seconds is None else time.monotonic() + seconds
            while deadline is None or time.monotonic() < deadline:
                time.sleep(0.1)

    @hw.command(
        help="Print a starting hardware.toml for a robot (one Damiao motor per joint and gripper).",
        epilog=examples(("A file to edit for your motors' CAN ids", "xr1 hw template --robot ur5e > hardware.toml")),
    )
    def template(robot: str = ROBOT) -> None:
        from xr1cli.hardware.config import hardware_template
        from xr1cli.robots.description import load_robot

        typer.echo(hardware_template(load_robot(robot)), nl=False)

    app.add_typer(hw, name="hw")


def _print(reports: list, bus) -> None:  # noqa: ANN001
    from rich.table import Table

    table = Table(title=f"motors on {bus.interface}:{bus.channel}")
    for col in ("joint", "id", "master", "state", "position", "T mos/rotor", "PMAX/VMAX/TMAX", "problems"):
        table.add_column(col)
    for r in reports:
        m = r.motor
        lim = f"{r.limits.pmax:g}/{r.limits.vmax:g}/{r.limits.tmax:g}" if r.limits else "-"
        pos = f"{r.position:+.4f}" if r.position is not None else "-"
        temps = f"{r.t_mos}/{r.t_rotor}" if r.t_mos is not None else "-"
        table.add_row(
            m.joint,
            f"0x{m.can_id:02X}",
            f"0x{m.master_id:02X}",
            r.state,
            pos,
            temps,
            lim,
            "; ".join(r.problems) or "ok",
        )
    console.print(table)


def _print_pipers(reports: list) -> None:
    from rich.table import Table

    table = Table(title="Piper arms")
    for col in ("arm", "bus", "mode", "state", "J1..J6 [rad]", "stroke [m]", "V", "T max", "enabled", "problems"):
        table.add_column(col)
    for r in reports:
        b = r.arm.bus
        table.add_row(
            r.arm.arm,
            f"{b.interface}:{b.channel}",
            r.ctrl_mode,
            r.state,
            " ".join(f"{x:+.3f}" for x in r.positions) or "-",
            f"{r.stroke:.4f}" if r.stroke is not None else "-",
            f"{r.voltage:.1f}" if r.voltage is not None else "-",
            f"{r.hottest}" if r.hottest is not None else "-",
            ",".join(map(str, r.enabled)) or "none",
            "; ".join(r.problems) or "ok",
        )
    console.print(table)
