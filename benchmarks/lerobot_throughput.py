"""LeRobot export and import throughput: frames/s with two cameras (default 96x96), per video codec.

    .venv/bin/python benchmarks/lerobot_throughput.py [--episodes 10] [--frames 200] [--size 96] [--codecs av1 h264]

Writes synthetic xr1 episodes (2 cameras, smooth random images, 7-d state/action, ee poses) to a temporary
folder, then times `export_lerobot` (JPEG decode + video encode + parquet) and `import_lerobot` of that export
(video decode + JPEG encode + MCAP write), in frames/s (one frame = both cameras + state + action), wall clock
and per CPU-second of this process (the cameras run on one thread each; on a shared machine the CPU-second
rate is the steadier figure). Best of --repeat.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from functools import partial
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tests.data.synth import robot_meta, write_episode  # noqa: E402
from xr1cli.data.lerobot import require  # noqa: E402
from xr1cli.data.lerobot.exporter import export_lerobot  # noqa: E402
from xr1cli.data.lerobot.importer import import_lerobot  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--frames", type=int, default=200)
    p.add_argument("--size", type=int, default=96)
    p.add_argument("--codecs", nargs="+", default=["av1", "h264"])
    p.add_argument("--repeat", type=int, default=2)
    p.add_argument("--smoke", action="store_true", help="2 episodes x 10 frames at 32 px, h264, once")
    a = p.parse_args()
    if a.smoke:
        a.episodes, a.frames, a.size, a.codecs, a.repeat = 2, 10, 32, ["h264"], 1
    require()  # imports pyarrow and PyAV (~1 s), not part of the rate
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "xr1"
        for k in range(a.episodes):
            write_episode(src, robot_meta(seed=k), n=a.frames, seed=k, name=f"ep{k:03d}", size=(a.size, a.size))
        n = a.episodes * a.frames
        print(f"{a.episodes} episodes x {a.frames} frames, 2 cameras {a.size}x{a.size}: {n} frames")
        print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores (wall rates drop with it)")
        for codec in a.codecs:
            wall = {"export": float("inf"), "import": float("inf")}
            cpu = dict(wall)
            for r in range(a.repeat):
                dst, back = Path(tmp) / f"lr-{codec}-{r}", Path(tmp) / f"back-{codec}-{r}"
                jobs = {
                    "export": partial(export_lerobot, src, dst, codec=codec),
                    "import": partial(import_lerobot, dst, back),
                }
                for what, run in jobs.items():
                    t0, c0 = time.perf_counter(), time.process_time()
                    run()
                    wall[what] = min(wall[what], time.perf_counter() - t0)
                    cpu[what] = min(cpu[what], time.process_time() - c0)
                shutil.rmtree(back)
            size = sum(f.stat().st_size for f in dst.rglob("*.mp4")) / 2**20
            print(
                f"{codec:5s} export {n / wall['export']:6.0f} frames/s ({n / cpu['export']:5.0f} per CPU-second)   "
                f"import {n / wall['import']:6.0f} frames/s ({n / cpu['import']:5.0f} per CPU-second)   "
                f"video {size:.1f} MiB"
            )


if __name__ == "__main__":
    main()
