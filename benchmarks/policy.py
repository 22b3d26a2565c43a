"""Policy benchmark: chunk-inference latency, training throughput and peak memory of a policy preset.

    .venv/bin/python benchmarks/policy.py [--preset cpu] [--threads 2] [--repeats 30]

Latency is the full ``Policy.predict_chunk`` path (two 96 x 96 cameras resized to the trained size, state
normalization, backbone once, 10 Euler steps with the cached prefix (``--action-head regression``: one pass),
un-normalization) for a ur5e-shaped
embodiment. Training throughput is one optimizer step of pretraining (policy forward/backward + the frozen
stage-1 target encoding of the matching stage-1 preset). Weights are random: speed does not depend on them.

``--smoke``: the tiny preset, one thread, 2 repeats, 1 training step of batch 2: the test suite's check that the
script still runs (numbers meaningless).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import resource
import statistics
import time

import numpy as np
import torch


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--preset", default="cpu")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=30)
    ap.add_argument("--train-steps", type=int, default=5)
    ap.add_argument("--action-head", default=None, help="flow | regression (default: the preset's)")
    ap.add_argument("--smoke", action="store_true", help="tiny preset, 2 repeats, 1 step: does it still run")
    args = ap.parse_args()
    if args.smoke:
        args.preset, args.threads, args.repeats, args.train_steps = "tiny", 1, 2, 1
    torch.set_num_threads(args.threads)

    from xr1cli.data.stats import DatasetStats, Moments
    from xr1cli.models.flow import sample_time
    from xr1cli.models.policy.config import get_policy_preset
    from xr1cli.models.policy.language import build_vocabulary
    from xr1cli.models.policy.model import XR1Policy
    from xr1cli.models.presets import get_preset
    from xr1cli.models.uvmc import UVMCModel
    from xr1cli.policy import Policy
    from xr1cli.robots.description import load_robot
    from xr1cli.robots.interface import Observation
    from xr1cli.train.synthetic import synthetic_batch

    cfg = get_policy_preset(args.preset)
    if args.action_head:
        cfg = dataclasses.replace(cfg, action_head=args.action_head).validate()
    torch.manual_seed(0)
    model = XR1Policy(cfg, build_vocabulary([])).eval()
    n_params = sum(p.numel() for p in model.parameters())
    # The embodiment entry a trained checkpoint's config holds (train/stage2.py `_robots`), from the robot's
    # description, so the benchmark breaks where a real checkpoint would, not on a hand-written subset of keys.
    ur5e = load_robot("ur5e")
    names = list(ur5e.action_names)  # a recording's state and action names are both the action names
    robots = {
        "ur5e": {
            "action_dim": len(names),
            "action_names": names,
            "state_names": names,
            "cameras": ["front", "wrist"],
            "camera_is_wrist": [False, True],
            "fps": ur5e.control_hz,
            "arm_dofs": [arm.dof for arm in ur5e.arms],
            "human_video": False,
        }
    }
    ident = Moments(1, np.zeros(len(names)), np.ones(len(names)))
    stats = DatasetStats({"ur5e": {"state": ident, "action": ident}})
    policy = Policy(model, {"robots": robots}, stats, torch.device("cpu"), None)
    rng = np.random.default_rng(0)
    obs = Observation(
        {c: rng.integers(0, 256, (96, 96, 3), dtype=np.uint8) for c in ("front", "wrist")},
        rng.uniform(-1, 1, 6),
        np.array([0.5]),
        0.0,
    )
    instruction = "put the red cube on the green pad"
    for _ in range(3):
        policy.predict_chunk(obs, instruction, "ur5e", seed=0)
    times, cpu = [], []
    for i in range(args.repeats):
        t, c = time.perf_counter(), time.process_time()
        policy.predict_chunk(obs, instruction, "ur5e", seed=i)
        times.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    med = statistics.median(times)
    load = os.getloadavg()[0]
    print(f"preset {cfg.name}: {n_params / 1e6:.2f}M parameters, {args.threads} threads, load average {load:.1f}")
    passes = f"{cfg.expert.flow_steps} flow steps" if cfg.action_head == "flow" else "one regression pass"
    print(
        f"chunk latency (H={cfg.chunk}, 2 cameras 96x96 -> {cfg.image.image_size}, {passes}): "
        f"median {med * 1e3:.1f} ms, p90 {sorted(times)[int(0.9 * len(times))] * 1e3:.1f} ms "
        f"-> {cfg.chunk / med:,.0f} actions/s; CPU time {statistics.median(cpu) * 1e3:.1f} ms (all threads)"
    )

    s1 = UVMCModel(get_preset(args.preset if args.preset in ("tiny", "cpu", "paper") else "cpu")).eval()
    model.train()
    opt = torch.optim.AdamW(model.parameters(), lr=1e-4)
    b = 2 if args.smoke else cfg.batch_size
    batch = synthetic_batch(b, cfg.image.image_size, cameras=2)
    batch["instruction"] = [instruction] * b
    step_times = []
    for i in range(args.train_steps + 1):
        t = time.perf_counter()
        with torch.no_grad():
            codes = s1.encode(batch)
        targets = {
            "motion": codes["motion"][..., : cfg.code_dim],
            "vision": codes["vision"][..., : cfg.code_dim],
        }
        out = model(batch, torch.randn(b, cfg.chunk, cfg.max_dim), sample_time(b), targets)
        loss = sum(w * s / c.clamp_min(1) for s, c, w in out.terms.values())
        opt.zero_grad()
        loss.backward()
        opt.step()
        if i:  # the first step warms up allocators
            step_times.append(time.perf_counter() - t)
    step = statistics.median(step_times)
    print(f"training: batch {b}, {step * 1e3:.0f} ms/step -> {b / step:.1f} samples/s (incl. stage-1 targets)")
    print(f"peak memory (max RSS): {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")


if __name__ == "__main__":
    main()
