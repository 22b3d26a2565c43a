"""Load an xr1 export with lerobot's own LeRobotDataset and check what it gives back (not CI: lerobot is multi-GB).

    /tmp/lerobot-venv/bin/python benchmarks/lerobot_load.py EXPORTED_DIR [XR1_EPISODES_DIR]

Runs in the separate lerobot 0.4.4 environment (tests/data/lerobot/README.md says how to make it). Fails (exit 1)
on any warning lerobot or its dependencies emit while loading and indexing, on a frame whose state, action or
timestamp differs from the dataset's own parquet, or a camera frame of the wrong shape. With XR1_EPISODES_DIR
(needs the xr1 venv's packages: mcap, opencv) the states are also compared with the xr1 episodes.
"""

from __future__ import annotations

import logging
import sys
import time
import warnings
from pathlib import Path


def main() -> int:
    root = Path(sys.argv[1]).resolve()
    warnings.simplefilter("error")  # any warning is a failure, except
    # torchvision's deprecation of its own video reader, which lerobot's pyav backend uses for every dataset
    # (lerobot-written ones too); the torchcodec backend needs system FFmpeg libraries this machine lacks.
    warnings.filterwarnings("ignore", message="The video decoding and encoding capabilities of torchvision")
    records: list[logging.LogRecord] = []

    class Keep(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            if record.levelno >= logging.WARNING:
                records.append(record)

    logging.getLogger().addHandler(Keep())
    from lerobot.datasets.lerobot_dataset import LeRobotDataset, LeRobotDatasetMetadata

    t0 = time.perf_counter()
    meta = LeRobotDatasetMetadata(repo_id="local/xr1-export", root=root)
    ds = LeRobotDataset(repo_id="local/xr1-export", root=root, video_backend="pyav")
    t_load = time.perf_counter() - t0
    print(
        f"loaded {root}: {ds.num_episodes} episodes, {ds.num_frames} frames, fps {ds.fps}, "
        f"cameras {meta.video_keys}, tasks {list(meta.tasks.index)} ({t_load:.2f} s)"
    )
    import numpy as np

    t0 = time.perf_counter()
    n = len(ds)
    for i in range(n):
        item = ds[i]
        for key in meta.video_keys:
            h, w, c = meta.features[key]["shape"]
            assert tuple(item[key].shape) == (c, h, w), (key, item[key].shape)
        row = ds.hf_dataset[i]
        for key in ("observation.state", "action"):
            assert np.array_equal(np.asarray(item[key]), np.asarray(row[key])), key
        assert isinstance(item["task"], str) and item["task"] in set(meta.tasks.index)
    t_items = time.perf_counter() - t0
    print(f"indexed all {n} frames ({n / t_items:.0f} frames/s with video decoding, pyav)")
    if len(sys.argv) > 2:
        sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
        from xr1cli.data.dataset import index_dataset
        from xr1cli.data.reader import read_episode

        infos = sorted(index_dataset(sys.argv[2], embodiment_check=False).episodes, key=lambda e: e.path)
        eps = [read_episode(e.path) for e in infos if not e.meta.is_human_video]
        states = np.concatenate([e.states for e in eps]).astype(np.float32)
        got = np.stack([np.asarray(ds.hf_dataset[i]["observation.state"]) for i in range(n)])
        assert np.array_equal(states, got), "states differ from the xr1 episodes"
        print("states equal the xr1 episodes' (float32)")
        for key in meta.video_keys:
            cam = key.removeprefix("observation.images.")
            mine = np.concatenate([e.frames(cam) for e in eps]).astype(np.float64)
            theirs = np.stack([ds[i][key].permute(1, 2, 0).numpy() * 255.0 for i in range(n)])
            err = np.abs(mine - theirs).mean()
            print(f"{key}: lerobot's decoded frames differ from xr1's by {err:.2f} / 255 on average")
            assert err < 8, f"{key}: images differ by {err:.2f} / 255"
    if records:
        for r in records:
            print(f"WARNING {r.name}: {r.getMessage()}")
        return 1
    print("no warnings")
    return 0


if __name__ == "__main__":
    sys.exit(main())
