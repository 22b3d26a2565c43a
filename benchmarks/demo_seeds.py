"""`xr1 demo` over several training seeds: each seed's success rate, the spread, and the time per run.

One run is one draw of a distribution; this script trains the demo with N training seeds on the SAME recorded
demonstrations (recorded once, shared) and evaluates each on the same unseen seeds (paired), then prints a table.

Usage: `.venv/bin/python benchmarks/demo_seeds.py [--seeds 0 1 2] [--out /tmp/demo_seeds] [--quick]`
(~10-15 min per seed on the 2-core machine; `--quick` is the tiny version, about a minute per seed; `--base CKPT`:
`xr1 demo --base CKPT`, stage 3 of another base model; `--from-scratch`: `xr1 demo --from-scratch`, all three
stages).
`--smoke`: `--quick` with one seed in a temporary folder (removed; `--out` to keep it), the test suite's check
that the script still runs (numbers meaningless).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def run_seed(out: Path, seed: int, shared: Path | None, a: argparse.Namespace) -> dict:
    folder = out / f"seed-{seed}"
    folder.mkdir(parents=True, exist_ok=True)
    if shared is not None and not (folder / "episodes").exists():
        (folder / "episodes").symlink_to(shared.resolve(), target_is_directory=True)
    start = time.perf_counter()
    cmd = [sys.executable, "-m", "xr1cli.cli.main", "demo", "--out", str(folder), "--seed", str(seed), "--uvmc", a.uvmc]
    flags = ["--quick"] if a.quick else []
    flags += ["--from-scratch"] if a.from_scratch else ["--base", str(a.base)] if a.base else []
    subprocess.run([*cmd, *flags], check=True, env={**os.environ, "MUJOCO_GL": "egl"})
    agg = json.loads((folder / "deploy" / "results.json").read_text())["aggregate"]
    return {"seed": seed, "minutes": (time.perf_counter() - start) / 60, **agg}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--out", type=Path, help="work folder (default: /tmp/demo_seeds; --smoke: a temporary one)")
    p.add_argument("--quick", action="store_true", help="the demo's tiny budget (smoke run)")
    p.add_argument("--base", type=Path, help="fine-tune this base model (default: the shipped one)")
    p.add_argument("--from-scratch", action="store_true", help="xr1 demo --from-scratch: all three stages")
    p.add_argument("--uvmc", default="both", help="both (XR-1) | none (the baseline)")
    p.add_argument("--episodes-from", type=Path, help="reuse this finished recording instead of recording")
    p.add_argument("--smoke", action="store_true", help="--quick, one seed, a temporary folder: does it still run")
    a = p.parse_args(argv)
    if not a.smoke:
        return run(a, a.out or Path("/tmp/demo_seeds"))
    a.quick, a.seeds = True, a.seeds[:1]
    with tempfile.TemporaryDirectory(prefix="xr1-smoke-demo-seeds-") as tmp:
        return run(a, a.out or Path(tmp))


def run(a: argparse.Namespace, out: Path) -> int:
    """Train and evaluate every seed of ``a.seeds`` under ``out``; print the table and write ``out/seeds.json``."""
    a.out = out
    rows = []
    for i, seed in enumerate(a.seeds):
        shared = a.episodes_from if i == 0 else a.out / f"seed-{a.seeds[0]}" / "episodes"
        rows.append(run_seed(a.out, seed, shared, a))
        print(json.dumps(rows[-1]), flush=True)
    print("\n| training seed | success | 95 % CI | median reach [mm] | minutes |\n|---|---|---|---|---|")
    for r in rows:
        lo, hi = r["ci95"]
        reach = r.get("median_reach_mm")
        print(
            f"| {r['seed']} | {r['successes']}/{r['episodes']} = {100 * r['success_rate']:.0f} % | "
            f"{100 * lo:.0f}-{100 * hi:.0f} % | {'-' if reach is None else f'{reach:.0f}'} | {r['minutes']:.1f} |"
        )
    rates = [100 * r["success_rate"] for r in rows]
    print(
        f"\nmedian {statistics.median(rates):.0f} %, worst {min(rates):.0f} %, best {max(rates):.0f} % over {len(rows)} seeds"
    )
    (a.out / "seeds.json").write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
