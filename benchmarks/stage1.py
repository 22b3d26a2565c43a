"""Stage-1 speed and memory (and, optionally, code quality) on synthetic moving-square windows.

    .venv/bin/python benchmarks/stage1.py                       # throughput of the cpu preset, 96x96, 2 cameras
    .venv/bin/python benchmarks/stage1.py --preset tiny --image 32
    .venv/bin/python benchmarks/stage1.py --learn-minutes 10    # train the preset for 10 min, measure the codes
    .venv/bin/python benchmarks/stage1.py --smoke               # both paths at the tiny preset, a few steps

Throughput: training steps (forward + backward + AdamW) on pre-built batches, after warm-up steps.
Peak memory: the process's peak resident set (resource.getrusage), before and after training.
Code quality (--learn-minutes): on held-out windows, the nearest-neighbour agreement of motion and vision codes
with the window's (task, phase) (xr1cli.models.analysis) and the action reconstruction error from the codes
against the best constant predictor.
"""

from __future__ import annotations

import argparse
import resource
import shlex
import sys
import tempfile
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from xr1cli.models.analysis import retrieval_stats  # noqa: E402
from xr1cli.models.flow import sample_time  # noqa: E402
from xr1cli.models.presets import get_preset, with_overrides  # noqa: E402
from xr1cli.models.uvmc import UVMCModel  # noqa: E402
from xr1cli.train.config import TrainConfig  # noqa: E402
from xr1cli.train.loop import train  # noqa: E402
from xr1cli.train.stage1 import build_stage  # noqa: E402
from xr1cli.train.synthetic import SyntheticWindows, collate  # noqa: E402


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def throughput(preset: str, image: int, batch: int, steps: int) -> None:
    cfg = get_preset(preset)
    cfg = with_overrides(cfg, batch_size=batch)
    import dataclasses

    cfg = dataclasses.replace(cfg, vision=dataclasses.replace(cfg.vision, image_size=image))
    torch.manual_seed(0)
    model = UVMCModel(cfg)
    opt = torch.optim.AdamW(model.parameters(), 1e-4)
    ds = SyntheticWindows(batch * 4, image)
    batches = [collate([ds[i * batch + j] for j in range(batch)]) for i in range(4)]
    rss0 = peak_rss_mb()

    def step(i: int) -> None:
        b = batches[i % len(batches)]
        out = model(b, torch.randn(batch, cfg.chunk, cfg.max_dim), sample_time(batch))
        loss = sum(w * s / c.clamp_min(1) for s, c, w in out.terms.values())
        opt.zero_grad()
        loss.backward()
        opt.step()

    for i in range(3):
        step(i)
    t0 = time.perf_counter()
    for i in range(steps):
        step(i)
    dt = time.perf_counter() - t0
    n_params = sum(p.numel() for p in model.parameters())
    print(f"preset {preset}: {n_params / 1e6:.2f}M parameters, images {image}x{image}, 2 camera slots, batch {batch}")
    print(f"  {steps} steps in {dt:.1f} s: {steps / dt:.2f} steps/s, {steps * batch / dt:.1f} samples/s")
    print(f"  peak RSS: {rss0:.0f} MB after building, {peak_rss_mb():.0f} MB after training")
    print(f"  torch threads: {torch.get_num_threads()}")


def learn(
    preset: str, minutes: float, seed: int, lr: float, batch: int | None, steps: int | None = None, windows: int = 4096
) -> None:
    """Train ``preset`` for ``minutes`` (or exactly ``steps`` steps) on ``windows`` synthetic windows; print the
    codes' quality."""
    cfg = with_overrides(get_preset(preset), batch_size=batch)
    torch.manual_seed(seed)
    train_ds = SyntheticWindows(windows, cfg.vision.image_size, seed=seed)
    if steps is None:
        stage = build_stage(cfg, train_ds, collate, {"synthetic": True})
        # Steps that fit the budget, from a short timing run.
        with tempfile.TemporaryDirectory() as tmp:
            probe = TrainConfig(
                steps=10**6, batch_size=cfg.batch_size, warmup_steps=100, save_every=10**9, log_every=50
            )
            train(stage, probe, Path(tmp) / "warm", progress=False, stop_at=3)  # imports, allocator warm-up
            t0 = time.perf_counter()
            train(stage, probe, Path(tmp) / "probe", progress=False, stop_at=5)
            per_step = (time.perf_counter() - t0) / 5
        steps = max(50, int(minutes * 60 / per_step))
    import dataclasses

    # The quantizer warm-up is 5% of the preset's 3000 steps; keep that share of a shorter run.
    cfg = dataclasses.replace(
        cfg,
        quantizer=dataclasses.replace(
            cfg.quantizer, warmup_steps=max(1, steps * cfg.quantizer.warmup_steps // cfg.steps)
        ),
    )
    torch.manual_seed(seed)
    stage = build_stage(cfg, train_ds, collate, {"synthetic": True})
    with tempfile.TemporaryDirectory() as tmp:
        tc = TrainConfig.for_run(cfg, steps=steps, lr=lr, save_every=10**9, log_every=50)
        t0 = time.perf_counter()
        res = train(stage, tc, Path(tmp) / "run", progress=False)
        dt = time.perf_counter() - t0
    model = stage.model.eval()
    test = SyntheticWindows(
        min(256, windows), cfg.vision.image_size, seed=seed + 1, human_fraction=0.0, missing_camera_fraction=0.0
    )
    batch = collate([test[i] for i in range(len(test))])
    codes = model.encode(batch)
    labels = [test.labels(i) for i in range(len(test))]
    task = [t for t, _ in labels]
    phase = [p for _, p in labels]
    stats = retrieval_stats(codes["motion"], codes["vision"][:, 0], task, phase)
    torch.manual_seed(0)
    rec = model.decode_actions(codes["motion"], batch["state"], torch.randn(batch["actions"].shape), batch["dim_mask"])
    valid = batch["action_time_mask"][:, :, None] & batch["dim_mask"][:, None]
    err = (rec - batch["actions"]).pow(2)[valid].mean()
    per_dim_mean = (batch["actions"] * valid).sum((0, 1)) / valid.sum((0, 1)).clamp_min(1)
    base = (batch["actions"] - per_dim_mean).pow(2)[valid].mean()
    side = cfg.vision.image_size
    print(
        f"{preset} preset, {steps} steps of batch {cfg.batch_size} in {dt / 60:.1f} min on synthetic {side}x{side} squares"
    )
    print("  last metrics: " + ", ".join(f"{k} {v:.3g}" for k, v in res.last_metrics.items() if k != "step"))
    for line in stats.lines():
        print("  " + line)
    print(f"  action reconstruction MSE from motion codes: {float(err):.3f} (constant predictor {float(base):.3f})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--preset", default="cpu")
    ap.add_argument("--image", type=int, default=None, help="image side [px] (default: the preset's)")
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--learn-minutes", type=float, default=0.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--lr", type=float, default=3e-4, help="--learn-minutes: peak learning rate")
    ap.add_argument("--learn-batch", type=int, default=None, help="--learn-minutes: batch (default: the preset's)")
    ap.add_argument("--smoke", action="store_true", help="both paths, tiny preset, a few steps: does it still run")
    args = ap.parse_args()
    print("command: .venv/bin/python benchmarks/stage1.py " + shlex.join(sys.argv[1:]))
    if args.smoke:  # the test suite's check that the script still runs (numbers meaningless)
        throughput("tiny", 32, 2, 1)
        learn("tiny", 0.0, args.seed, args.lr, 4, steps=3, windows=32)
        return
    if args.learn_minutes > 0:
        learn(args.preset, args.learn_minutes, args.seed, args.lr, args.learn_batch)
    else:
        throughput(args.preset, args.image or get_preset(args.preset).vision.image_size, args.batch, args.steps)


if __name__ == "__main__":
    main()
