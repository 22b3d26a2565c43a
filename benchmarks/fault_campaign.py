"""The randomised fault campaign at size: many trip / clear / re-arm cycles on emulated robots, the wire sniffed.

Runs :class:`xr1cli.hardware.diagnostics.campaign.Campaign` (the test suite runs it at a few cycles) on each ``--robots``
(default: agilex_dual, two Piper arms; ur5e, Damiao motors), ``--cycles`` (40) each, twice: at the shipped
hardware.toml timeouts (what the timing budget in docs/hardware.md is about) and with the feedback and motor
timeouts widened to 0.3 s (fewer trips a starved host causes by itself, so the re-arm paths run more often); a
Piper robot also against the second emulated controller (``StrictPiperController``: another reading of the SDK's
documents, which refuses and counts every enable or target after a stop itself).
Prints per run the counts (cycles, trips, trip lines, re-arms that ran / refused / aborted, unplanned trips,
invariant violations, sniffed frames) and per fault kind the worst time from the fault to the trip, to the first
safe-state frame on the wire and to the motors being safe at the emulator. Exits 1 on any invariant violation.

Run: ``.venv/bin/python benchmarks/fault_campaign.py [--cycles 40] [--robots agilex_dual ur5e] [--seed 0]``
Goal: 0 violations; every trip one line naming the fault; every re-arm runs or refuses with one line.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from xr1cli.hardware.diagnostics.campaign import Campaign, campaign_hardware  # noqa: E402
from xr1cli.hardware.emulation.piper_sdk_controller import StrictPiperController  # noqa: E402
from xr1cli.robots.description import load_robot  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", nargs="+", default=["agilex_dual", "ur5e"])
    ap.add_argument("--cycles", type=int, default=40)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=Path, help="also write every run's counts and timings here")
    ap.add_argument("--smoke", action="store_true", help="2 cycles per robot and controller, widened timeouts")
    args = ap.parse_args()
    configs = [("widened", False, None)] if args.smoke else [("shipped", True, None), ("widened", False, None)]
    cycles = 2 if args.smoke else args.cycles
    runs, violations = [], 0
    for name in args.robots:
        description = load_robot(name)
        piper = bool(campaign_hardware(description).piper_arms)
        for label, shipped, controller in configs + ([("widened", False, StrictPiperController)] if piper else []):
            hw = campaign_hardware(description, shipped=shipped)
            campaign = Campaign(description, hw, seed=args.seed, controller=controller)
            result = campaign.run(cycles)
            emulated = "strict" if controller is not None else "xr1" if piper else "damiao"
            summary = {"timeouts": label, "controller": emulated, **result.summary()}
            print(json.dumps(summary), flush=True)
            for kind, row in sorted(result.by_kind().items()):
                print(f"  {kind:<22} {json.dumps(row)}", flush=True)
            for line in result.violations:
                print(f"  VIOLATION {line}", flush=True)
            for line in result.unplanned:
                print(f"  unplanned: {line}", flush=True)
            violations += len(result.violations)
            runs.append({**summary, "by_kind": result.by_kind(), "violations": result.violations,
                         "unplanned": result.unplanned})  # fmt: skip
    if args.json is not None:
        args.json.write_text(json.dumps(runs, indent=1) + "\n")
    print(f"invariant violations: {violations}", flush=True)
    return 1 if violations else 0


if __name__ == "__main__":
    sys.exit(main())
