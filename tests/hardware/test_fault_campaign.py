"""The randomised fault campaign at a small size, on both robots: Piper arms (agilex_dual) and Damiao motors (ur5e).

Every cycle injects a fault of a random kind on a random arm or motor at a random moment, trips, sometimes re-arms
before clearing or presses the e-stop during the re-arm, clears and re-arms. A sniffer on every bus and a tee on
stderr check the invariants (xr1cli/hardware/diagnostics/campaign.py): no enable or target between a stop and the next
resume, no unannounced stop, one line per trip, every re-arm runs or refuses with one line. The Piper campaign
also runs against a second emulated controller with another state machine (``StrictPiperController``: targets
and enables in standby dropped, the gripper enabled separately, every frame after a stop but a resume or a
disable refused and counted), so xr1 is not only checked against its own reading of the protocol. The larger run
is ``benchmarks/fault_campaign.py``.
"""

from __future__ import annotations

import pytest

from xr1cli.hardware.diagnostics.campaign import Campaign, campaign_hardware
from xr1cli.hardware.diagnostics.sniffer import Sniffed, damiao_violations, piper_violations
from xr1cli.hardware.emulation.piper_sdk_controller import StrictPiperController
from xr1cli.robots.description import load_robot


@pytest.mark.slow  # ~8 s per robot: `make test` runs it, `make test-fast` leaves it out
@pytest.mark.parametrize(
    ("robot", "cycles", "seed", "controller"),
    [("agilex_dual", 10, 3, None), ("agilex_dual", 8, 5, StrictPiperController), ("ur5e", 7, 1, None)],
    ids=["piper", "piper-strict-controller", "damiao"],
)
def test_a_small_fault_campaign_keeps_every_invariant(robot: str, cycles: int, seed: int, controller) -> None:
    description = load_robot(robot)
    campaign = Campaign(description, campaign_hardware(description), seed=seed, rearm_before_clear=0.3,
                        estop_during_rearm=0.2, controller=controller)  # fmt: skip
    result = campaign.run(cycles)
    assert result.violations == [], result.violations
    assert len(result.cycles) == cycles and result.trips == cycles
    assert all(c.trip_lines == 1 for c in result.cycles), [(c.kind, c.trip_lines) for c in result.cycles]
    assert all(c.rearms and c.rearms[-1] == "ran" for c in result.cycles), [c.rearms for c in result.cycles]
    assert result.count("refused") >= 1  # a re-arm before clearing was tried, and refused
    assert all("\n" not in line and "it stays disabled" in line for line in result.rearm_lines)
    # a starved host may trip its watchdog first (then the line names that, truthfully); most name the fault
    assert sum(c.named for c in result.cycles) >= cycles - 2, [(c.kind, c.reason) for c in result.cycles]
    assert len({c.kind for c in result.cycles}) >= 4
    assert result.wire_frames > 100


PIPER_KINDS = 13  # arm state, undefined state, collision, communication and limit bits, driver bit,
# over-temperature, lost enable, gripper bit, gripper lost enable, feedback lost and late, host stall
DAMIAO_KINDS = 7  # motor fault, undefined state, silent motor, replies lost and late, lost enable, host stall


@pytest.mark.slow  # one cycle per fault kind: ~15 s per robot
@pytest.mark.parametrize(("robot", "kinds"), [("agilex_dual", PIPER_KINDS), ("ur5e", DAMIAO_KINDS)])
def test_every_fault_kind_trips_once_and_rearms(robot: str, kinds: int) -> None:
    description = load_robot(robot)

    def run():  # noqa: ANN202
        campaign = Campaign(description, campaign_hardware(description), seed=7, rearm_before_clear=0.5,
                            estop_during_rearm=0.0)  # fmt: skip
        return campaign.run(kinds, each_kind=True)

    result = run()
    if result.violations and all(_host_starved(v) for v in result.violations):
        # A 2-core machine can stall this process for longer than the host watchdog inside a re-arm (seen once:
        # 278 ms); the watchdog tripping then is right. A defect that makes a re-arm trip does so again: run once more.
        result = run()
    assert result.violations == [], result.violations
    assert len({c.kind for c in result.cycles}) == len(result.cycles) >= kinds - 1  # a starved host may skip one
    for c in result.cycles:
        assert c.trip_lines == 1 and c.rearms[-1] == "ran", (c.kind, c.trip_lines, c.rearms)


def _host_starved(violation: str) -> bool:
    """A re-arm's only trip line is the host watchdog's: the process did not run a servo cycle in time."""
    return (
        violation.startswith("a re-arm printed trip lines:")
        and violation.count("tripped:") == 1
        and ("(host watchdog)" in violation)
    )


def _f(t: float, arb: int, *data: int) -> Sniffed:
    return Sniffed(t, arb, bytes(data).ljust(8, b"\0"))


def test_the_wire_checks_see_an_enable_after_a_stop() -> None:
    stop, resume = _f(0.0, 0x150, 0x01), _f(0.2, 0x150, 0x02)
    enable, target = _f(0.1, 0x471, 0x07, 0x02), _f(0.1, 0x155)
    assert piper_violations([stop, enable]) == ["enable (0x471) 100.0 ms after a stop, no resume between"]
    assert piper_violations([stop, target]) == ["joint target (0x155) 100.0 ms after a stop, no resume between"]
    assert piper_violations([stop, _f(0.1, 0x159, 0, 0, 0, 0, 0, 0, 0x01)]) != []  # a gripper enable
    assert piper_violations([stop, _f(0.1, 0x471, 0x07, 0x01), _f(0.1, 0x159), resume, _f(0.3, 0x151)]) == []
    ff = [0xFF] * 7
    assert damiao_violations([_f(0.0, 0x02, *ff, 0xFD), _f(0.01, 0x02, 1, 2, 3, 4, 5, 6, 7, 8)]) != []
    assert damiao_violations([_f(0.0, 0x02, *ff, 0xFD), _f(0.01, 0x02, *ff, 0xFC), _f(0.02, 0x02, 1)]) == []


def test_the_strict_controller_refuses_and_counts_what_follows_a_stop() -> None:
    from xr1cli.hardware.piper import protocol as pp

    c = StrictPiperController()
    c._command(*pp.encode_enable(pp.ALL_MOTORS, True))  # standby: nothing enables
    for frame in pp.encode_joint_targets([0.3, 0.5, -0.5, 0, 0, 0]):
        c._command(*frame)  # standby: dropped, not kept
    assert not any(c.enabled) and c.target[0] == 0.0
    c._command(*pp.encode_mode(pp.ModeCommand()))
    c._command(*pp.encode_enable(pp.ALL_MOTORS, True))
    assert all(c.enabled[:6]) and not c.enabled[6]  # the gripper is enabled separately
    c._command(*pp.encode_gripper(pp.GripperCommand(0.02)))
    assert c.enabled[6]
    c._command(*pp.encode_emergency(pp.Emergency.STOP))
    c._command(*pp.encode_enable(pp.ALL_MOTORS, False))
    c._command(*pp.encode_gripper(pp.GripperCommand(0.02, 0.0, pp.GripperCode.DISABLE)))
    assert c.after_stop == [] and not any(c.enabled)
    c._command(*pp.encode_enable(pp.ALL_MOTORS, True))
    c._command(*pp.encode_mode(pp.ModeCommand()))
    assert c.after_stop == ["enable (0x471) after a stop", "control mode (0x151) after a stop"]
    assert not any(c.enabled)
    c._command(*pp.encode_emergency(pp.Emergency.RESUME))
    assert not c.stopped and c.mode.ctrl_mode is pp.CtrlMode.STANDBY


def test_only_a_lone_host_watchdog_trip_inside_a_re_arm_counts_as_a_starved_host() -> None:
    line = (
        "robot 'agilex_dual' tripped: command stream stopped: no servo cycle for 278 ms (host watchdog) — the robot;"
        " safe state: disabled (every motor disabled); re-arm with rearm() or reconnect"
    )
    seen = f"a re-arm printed trip lines: {[line]}"
    assert _host_starved(seen)
    assert not _host_starved(seen.replace("(host watchdog)", "(motor timeout)"))
    hot = "robot 'agilex_dual' tripped: joint 4 is hot"
    assert not _host_starved(f"a re-arm printed trip lines: {[line, hot]}")
    assert not _host_starved("a refused re-arm left a motor enabled (host watchdog)")
