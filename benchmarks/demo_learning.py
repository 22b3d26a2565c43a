"""Does a trained policy use its cameras, and does it succeed in closed loop? (the numbers in docs/demo.md)

    MUJOCO_GL=egl OMP_NUM_THREADS=1 .venv/bin/python benchmarks/demo_learning.py CKPT DATA --task press_button \\
        [--seeds 20] [--train-seeds 0] [--chunking replan:10]
    MUJOCO_GL=egl OMP_NUM_THREADS=1 .venv/bin/python benchmarks/demo_learning.py --smoke [--out DIR]

Prints, for a stage-2/3 checkpoint and the episode folder it was trained on:

- image influence: the mean change of predicted (normalized) actions when every image is zeroed, against the
  change from another noise draw. Near 0: the policy does not look;
- at t = 0 every episode starts from the same joint state, so only the images say where the object is: the
  correlation between predicted and recorded base-joint targets at the chunk's end (0: blind);
- resampler attention entropy (attention pooling only; uniform = ln(patches): a global average);
- closed-loop success on ``--seeds`` unseen seeds (from 100000) and on ``--train-seeds`` training seeds.

``--smoke`` (the test suite's check that the script still runs; the numbers mean nothing): records 2 scripted
press_button episodes at 32 px, trains a 2-step tiny stage-2 policy without latent tokens (no stage 1 needed), and
runs every measurement on it (closed loop: 1 unseen seed), all under ``--out`` (default: a temporary folder, removed).
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from xr1cli.data.windows import collate_windows
from xr1cli.deploy.evaluate import DeployConfig, evaluate
from xr1cli.deploy.sources import PolicySource
from xr1cli.policy import Policy
from xr1cli.robots.backends import make_robot
from xr1cli.sim.task_scene import SimScene
from xr1cli.train.stage1 import DataSpec, load_windows
from xr1cli.train.stage2 import window_config


def image_use(policy: Policy, data: str) -> None:
    cfg = policy.model.cfg
    mixed, _, _, _ = load_windows(DataSpec((data,), (1.0,)), window_config(cfg, None))
    samples = mixed.datasets[0].samples
    starts = [i for i in range(len(samples)) if samples[i][1] == 0][:48]
    b = collate_windows([mixed[i] for i in starts])
    noise = torch.from_numpy(
        np.random.default_rng(1).standard_normal((len(starts), cfg.chunk, cfg.max_dim), dtype=np.float32)
    )
    model = policy.model
    pred = model.sample(b, noise)
    blind = model.sample({**b, "image_t": torch.zeros_like(b["image_t"])}, noise)
    other = model.sample(b, torch.randn_like(noise))
    target = b["actions"][:, -1, 0]
    corr = float(np.corrcoef(pred[:, -1, 0].numpy(), target.numpy())[0, 1])
    print(
        f"image influence: {float((blind - pred).abs().mean()):.4f} (another noise draw: {float((other - pred).abs().mean()):.4f})"
    )
    print(f"t=0 base-joint target: corr(pred, recorded) = {corr:.2f} over {len(starts)} episodes")
    r = model.backbone.resampler
    if hasattr(r, "queries"):
        feats = model.backbone.image(b["image_t"][:, 0])
        n, w = feats.shape[0], r.queries.shape[-1]
        k, _ = r.kv(r.ln_kv(r.proj(feats))).chunk(2, -1)
        q = r.q(r.ln_q(r.queries)).expand(n, -1, -1)

        def split(t: torch.Tensor) -> torch.Tensor:
            return t.reshape(n, t.shape[1], r.heads, w // r.heads).transpose(1, 2)

        att = (split(q) @ split(k).transpose(-1, -2) / math.sqrt(w // r.heads)).softmax(-1)
        ent = float(-(att * att.clamp_min(1e-9).log()).sum(-1).mean())
        print(f"resampler attention entropy: {ent:.3f} (uniform: {math.log(feats.shape[1]):.3f})")


def closed_loop(
    policy: Policy, ckpt: str, task: str, seed: int, n: int, chunking: str, root: Path = Path("/tmp/xr1_demo_learning")
) -> None:
    robot = policy.embodiment_names[0]
    side = policy.model.cfg.image.image_size
    cams = tuple(policy.robots[robot]["cameras"])
    sim = make_robot("sim", robot, task=task, camera_size=(side, side), cameras=cams)
    start = time.perf_counter()
    out = root / f"s{seed}"
    cfg = DeployConfig(task=task, episodes=n, seed=seed, out=out, chunking=chunking, videos=0, save_rollouts=False)
    with sim:
        res = evaluate(sim, SimScene(sim), PolicySource(policy, robot), cfg, source_label=ckpt, backend="sim")
    ok = sum(e.success for e in res.episodes)
    print(
        f"closed loop {task}, seeds {seed}..{seed + n - 1}, {chunking}: {ok}/{n} ({time.perf_counter() - start:.0f} s)"
    )


def smoke_policy(folder: Path) -> tuple[str, str]:
    """(checkpoint, data) of a minimal run in ``folder``, made by the CLI's own commands in this process."""
    from xr1cli.cli.main import main as xr1

    data, ckpt = folder / "episodes", folder / "pretrain"
    record = ["record", "--robot", "ur5e", "--task", "press_button", "--episodes", "2", "--camera-size", "32"]
    train = ["pretrain", "--data", str(data), "--preset", "tiny", "--uvmc", "none", "--steps", "2", "--no-progress"]
    for argv in ([*record, "--out", str(data)], [*train, "--out", str(ckpt)]):
        if xr1(argv) != 0:
            raise SystemExit(f"xr1 {argv[0]} failed")
    return str(ckpt), str(data)


def measure(a: argparse.Namespace, root: Path) -> None:
    """Every measurement of the module docstring on ``a.checkpoint``; closed-loop results under ``root``."""
    torch.set_grad_enabled(False)
    policy = Policy.from_checkpoint(a.checkpoint)
    image_use(policy, a.data)
    if a.train_seeds:
        closed_loop(policy, a.checkpoint, a.task, 0, a.train_seeds, a.chunking, root)
    if a.seeds:
        closed_loop(policy, a.checkpoint, a.task, 100_000, a.seeds, a.chunking, root)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("checkpoint", nargs="?")
    p.add_argument("data", nargs="?")
    p.add_argument("--task", default="press_button")
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--train-seeds", type=int, default=0)
    p.add_argument("--chunking", default="replan:10")
    p.add_argument("--smoke", action="store_true", help="train a minimal policy and measure it: does it still run")
    p.add_argument("--out", type=Path, help="--smoke: work folder (default: a temporary one, removed)")
    a = p.parse_args()
    if not a.smoke:
        if a.checkpoint is None or a.data is None:
            p.error("CHECKPOINT and DATA are required (or --smoke)")
        measure(a, Path("/tmp/xr1_demo_learning"))
        return
    with tempfile.TemporaryDirectory(prefix="xr1-smoke-demo-learning-") as tmp:
        root = a.out or Path(tmp)
        a.checkpoint, a.data = smoke_policy(root)
        a.seeds, a.train_seeds = 1, 0  # one closed-loop episode: the training-seed path is the same call
        measure(a, root / "closed_loop")


if __name__ == "__main__":
    main()
