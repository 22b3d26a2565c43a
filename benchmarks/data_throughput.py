"""Training-window read throughput from a folder of episodes (JPEG decoding), beside MP4 decoding of the same frames.

    .venv/bin/python benchmarks/data_throughput.py [--episodes 16] [--frames 200] [--size 96] [--workers 0 2]

Writes synthetic episodes (2 cameras, smooth random images) to a temporary folder, then measures:

1. raw JPEG decode of every frame (cv2.imdecode), frames/s;
2. the same frames exported as MP4 (mp4v) and decoded with cv2.VideoCapture, frames/s;
3. WindowDataset + DataLoader(collate_windows), cold cache (every episode decoded once) and warm cache,
   windows/s and decoded frames/s, with each --workers setting.

``--smoke``: 2 episodes x 20 frames at 32x32, workers 0 and 1, the temporary folder removed at the end: the test
suite's check that the script still runs (numbers meaningless).
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import torch
from torch.utils.data import DataLoader, RandomSampler

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tests.data.synth import robot_meta, write_episode  # noqa: E402
from xr1cli.data.episode import decode_jpeg, read_episode  # noqa: E402
from xr1cli.data.video import export_video  # noqa: E402
from xr1cli.data.windows import WindowConfig, WindowDataset, collate_windows  # noqa: E402
from xr1cli.train.worker_tempdir import use_short_worker_tempdir  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--episodes", type=int, default=16)
    p.add_argument("--frames", type=int, default=200)
    p.add_argument("--size", type=int, default=96)
    p.add_argument("--workers", type=int, nargs="+", default=[0, 2])
    p.add_argument("--batch", type=int, default=64)
    p.add_argument("--smoke", action="store_true", help="2 tiny episodes, workers 0 and 1: does it still run")
    args = p.parse_args()
    if args.smoke:
        args.episodes, args.frames, args.size, args.workers, args.batch = 2, 20, 32, [0, 1], 8
    torch.set_num_threads(1)
    root = Path(tempfile.mkdtemp(prefix="xr1_bench_"))
    try:
        measure(args, root)
    finally:
        if args.smoke:  # the full run keeps its episodes for a look afterwards (as it always has)
            shutil.rmtree(root, ignore_errors=True)


def measure(args: argparse.Namespace, root: Path) -> None:
    """Write the synthetic episodes under ``root`` and print every measurement."""
    size = (args.size, args.size)
    t0 = time.perf_counter()
    for e in range(args.episodes):
        write_episode(root, robot_meta(), n=args.frames, seed=e, name=f"ep{e:03d}", size=size)
    n_frames = args.episodes * args.frames * 2  # two cameras
    print(f"wrote {args.episodes} episodes x {args.frames} frames x 2 cameras at {args.size}x{args.size} "
          f"in {time.perf_counter() - t0:.1f} s ({sum(f.stat().st_size for f in root.glob('*.mcap')) / 1e6:.1f} MB)")  # fmt: skip

    # 1. raw JPEG decode (bytes already in memory) and read+decode from the MCAP files
    eps = [read_episode(f) for f in sorted(root.glob("*.mcap"))]
    t0 = time.perf_counter()
    for ep in eps:
        for frames in ep.jpeg.values():
            for b in frames:
                decode_jpeg(b)
    dt = time.perf_counter() - t0
    print(f"JPEG decode (in memory), 1 process:       {n_frames / dt:8.0f} frames/s")
    t0 = time.perf_counter()
    for f in sorted(root.glob("*.mcap")):
        ep = read_episode(f)
        for cam in ep.meta.cameras:
            ep.frames(cam)
    dt = time.perf_counter() - t0
    print(f"MCAP read + JPEG decode, 1 process:       {n_frames / dt:8.0f} frames/s")

    # 2. MP4 of the same frames
    mp4s = []
    for f in sorted(root.glob("*.mcap")):
        for cam in ("front", "wrist"):
            mp4s.append(export_video(f, cam, root / "mp4" / f"{f.stem}_{cam}.mp4"))
    t0 = time.perf_counter()
    count = 0
    for m in mp4s:
        cap = cv2.VideoCapture(str(m))
        while True:
            ok, frame = cap.read()
            if not ok:
                break
            cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)
            count += 1
        cap.release()
    dt = time.perf_counter() - t0
    print(f"MP4 (mp4v) decode, 1 process:             {count / dt:8.0f} frames/s ({count} frames)")

    # 3. training windows
    cfg = WindowConfig(image_size=size, max_cameras=2)
    use_short_worker_tempdir()  # as the training loop does: workers' sockets must fit under TMPDIR
    for workers in args.workers:
        ds = WindowDataset(root, cfg, embodiment_check=False)
        n = len(ds)
        loader = DataLoader(
            ds, batch_size=args.batch, sampler=RandomSampler(ds, generator=torch.Generator().manual_seed(0)),
            collate_fn=collate_windows, num_workers=workers, persistent_workers=workers > 0,
        )  # fmt: skip
        for label in ("cold cache (decode)", "warm cache"):
            t0 = time.perf_counter()
            for _ in loader:
                pass
            dt = time.perf_counter() - t0
            # each window holds 2 frames per camera (t and t + gap)
            print(f"windows, workers={workers}, {label:19s}: {n / dt:8.0f} windows/s = {4 * n / dt:8.0f} frames/s "
                  f"(batch {args.batch}, {n} windows)")  # fmt: skip
        if workers == 0:
            for threads in (1, 2):
                ds = WindowDataset(root, WindowConfig(image_size=size, max_cameras=2, decode_threads=threads),
                                   embodiment_check=False)  # fmt: skip
                t0 = time.perf_counter()
                for e in range(len(ds.episodes)):
                    ds.frames(e)
                dt = time.perf_counter() - t0
                print(f"episode decode into the cache, decode_threads={threads}: {n_frames / dt:8.0f} frames/s")
    print(f"command: .venv/bin/python benchmarks/data_throughput.py --episodes {args.episodes} "
          f"--frames {args.frames} --size {args.size} --workers {' '.join(map(str, args.workers))}")  # fmt: skip


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
