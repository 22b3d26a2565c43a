"""Policy-training throughput (samples/s) of two code trees side by side, on the same data, interleaved.

The policy step of stages 2 and 3 without UVMC targets (`xr1 pretrain --uvmc none`, the `cpu` preset, batch 16)
is what the demo's stage 3 spends its time on. Each round runs every tree once, in turn, so a change of load on
this shared machine hits both alike; the ratio is the figure, not the absolute rate.

Usage: `.venv/bin/python benchmarks/train_throughput.py --data DIR --trees OLD_CHECKOUT . [--steps 60 --rounds 2]`
(a checkout of an older commit: `git worktree add /tmp/old COMMIT`). `--smoke`: tiny preset, 4 steps, this tree.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path


def samples_per_s(tree: Path, data: Path, steps: int, preset: str, work: Path) -> float:
    out = work / f"run-{len(list(work.iterdir()))}"
    env = {**os.environ, "PYTHONPATH": str(tree.resolve()), "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS", "1")}
    cmd = [
        sys.executable,
        "-m",
        "xr1cli.cli.main",
        "pretrain",
        "--uvmc",
        "none",
        "--data",
        str(data),
        "--out",
        str(out),
    ]
    cmd += ["--preset", preset, "--steps", str(steps), "--log-every", str(max(1, steps // 4)), "--no-progress"]
    subprocess.run(cmd, check=True, env=env, cwd=tree, capture_output=True)
    rows = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines() if line.strip()]
    return statistics.median(r["samples_per_s"] for r in rows[1:] or rows)  # the first period includes warm-up


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", type=Path, help="episode folder (e.g. the demo's demo_out/episodes)")
    p.add_argument("--trees", type=Path, nargs="+", default=[Path(".")], help="code trees (checkouts) to compare")
    p.add_argument("--steps", type=int, default=60)
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--preset", default="cpu")
    p.add_argument("--smoke", action="store_true", help="tiny preset, 4 steps, one round on generated data")
    a = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        if a.smoke:
            sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
            from tests.train.episodes import write_dataset

            a.data, a.steps, a.rounds, a.preset = write_dataset(work / "data", 2), 4, 1, "tiny"
        if a.data is None:
            p.error("--data DIR is needed (or --smoke)")
        (work / "runs").mkdir()
        rates: dict[str, list[float]] = {str(t): [] for t in a.trees}
        for _ in range(a.rounds):
            for tree in a.trees:
                rates[str(tree)].append(samples_per_s(tree, a.data, a.steps, a.preset, work / "runs"))
                print(f"{tree}: {rates[str(tree)][-1]:.1f} samples/s", flush=True)
    base = statistics.median(rates[str(a.trees[0])])
    print("\n| tree | samples/s (median of rounds) | vs first |\n|---|---|---|")
    for tree, r in rates.items():
        print(f"| {tree} | {statistics.median(r):.1f} | {statistics.median(r) / base:.2f}x |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
