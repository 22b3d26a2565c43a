"""A linear probe of policy checkpoints' image pathway: does it see where the button is?

    .venv/bin/python benchmarks/backbone_probe.py --checkpoint checkpoints/xr1-sim-base \
        --checkpoint checkpoints/xr1-sim-base-nouvmc [--seeds 60] [--frames 4] [--out probe.json]
    .venv/bin/python benchmarks/backbone_probe.py --smoke     # a tiny checkpoint in a temporary folder

Scenes: press_button on ur5e, reset with seeds 300000.. (a block no recording, choosing or reporting run uses).
Each episode is its front camera at reset, then ``--frames - 1`` more views with the arm at random joint offsets
(U(-0.3, 0.3) rad per joint, independent of the scene): what varies within an episode is the arm, what varies
between episodes is where the button is. The target is the button's world xy [m] from the task's keypoints.

Each checkpoint runs the inference path: ``Policy.batch`` preprocesses the observation (resize, [-1, 1], state
normalization) and the backbone runs on all cameras with the task's canonical instruction (one instruction for
every episode: the language adds no between-episode variance). Forward hooks read the front camera's
activations where the network computes them, at three levels:

- ``stem``: the patch embedding (the ResNet/conv stem's feature map, or a linear stem's patches), (P, C);
- ``tokens``: the image tokens entering the backbone (the image encoder's ViT, then its pooling), (tokens, W);
- ``backbone``: those tokens' outputs after the backbone transformer and its final LayerNorm, (tokens, W);

each pooled (mean over positions) and flattened. Per level: the share of the features' variance that lies
between episodes (``xr1cli.models.linear_probe.between_episode_fraction``: how much the features vary with the
scene at all, against the arm's motion), and the leave-one-episode-out ridge R^2 of the button's x and y
(``loeo_ridge_r2``; ridge strength by inner grouped 5-fold CV on the training episodes) over every frame (the arm
a nuisance) and over the reset frames alone (only the button differs). ``untrained`` is the first checkpoint's
config with fresh weights (torch seed 0): the floor a trained pathway should clear.

Prints the table; ``--out`` writes the numbers as JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("GOMP_SPINCOUNT", "1000")  # xr1cli.cli.OMP_SPIN, before torch loads OpenMP
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

PROBE_SEED = 300_000  # first seed of the probe's block: not 0.. (recording), 100000.. (choosing), 200000.. (reporting)
UNTRAINED_SEED = 0
LEVELS = ("stem", "tokens", "backbone")
BATCH = 32  # frames per forward pass
ARM_JITTER = 0.3  # [rad] half-range of the random arm poses after the reset frame


@dataclass(frozen=True)
class Scenes:
    observations: list[list]  # [episode][frame] Observation
    targets: np.ndarray  # (E, 2) the keypoint's world xy [m]
    instruction: str


def render_scenes(robot: str, task: str, keypoint: str, seeds: range, frames: int, size: int) -> Scenes:
    """Reset each seed and observe it, then ``frames - 1`` more times with the arms at random poses.

    The arms' joints are set to home + U(-ARM_JITTER, ARM_JITTER) [rad], drawn anew per frame from (seed,
    frame): arm motion independent of the target, so what varies within an episode is not where the button is,
    and a probe cannot read the button off an arm reaching for it."""
    import mujoco

    from xr1cli.robots.description import load_robot
    from xr1cli.sim.backend import SimRobot

    description = load_robot(robot)
    observations, targets = [], []
    with SimRobot(description, task=task, camera_size=(size, size)) as sim:
        arms = np.concatenate([sim.arm_qpos_indices(i) for i in range(len(description.arms))])
        for seed in seeds:
            episode = [sim.reset(seed)]
            targets.append(sim.keypoints()[keypoint][:2].copy())
            home = sim.data.qpos[arms].copy()
            for frame in range(1, frames):
                jitter = np.random.default_rng([seed, frame]).uniform(-ARM_JITTER, ARM_JITTER, len(arms))
                sim.data.qpos[arms] = home + jitter
                mujoco.mj_forward(sim.model, sim.data)
                episode.append(sim.observe())
            observations.append(episode)
        instruction = sim.task.instructions[0]
    return Scenes(observations, np.array(targets), instruction)


def untrained_policy(checkpoint: Path, seed: int = UNTRAINED_SEED):
    """The checkpoint's config, vocabulary, embodiments and statistics with freshly initialised weights."""
    import torch

    from xr1cli.checkpoints import open_checkpoint
    from xr1cli.data.stats import DatasetStats
    from xr1cli.models.policy.config import PolicyConfig
    from xr1cli.models.policy.model import XR1Policy
    from xr1cli.policy import Policy

    ck = open_checkpoint(checkpoint)
    with torch.random.fork_rng():
        torch.manual_seed(seed)
        model = XR1Policy(PolicyConfig.from_dict(ck.config["model"], checkpoint), ck.config["vocabulary"], False)
    return Policy(model.eval(), ck.config, DatasetStats.from_json(ck.stats), torch.device("cpu"), checkpoint)


def front_features(policy, scenes: Scenes, embodiment: str, camera: str) -> dict[str, np.ndarray]:
    """{level: (E, F, positions, dims)} activations of ``camera`` for every frame of ``scenes``."""
    import torch

    model, backbone = policy.model, policy.model.backbone
    slot = policy.layout(embodiment).cameras.index(camera)
    caught: dict[str, torch.Tensor] = {}
    hooks = [
        backbone.image.patch_embedding().register_forward_hook(lambda m, i, o: caught.__setitem__("stem", o)),
        backbone.resampler.register_forward_hook(lambda m, i, o: caught.__setitem__("tokens", o)),
    ]
    flat = [o for episode in scenes.observations for o in episode]
    out: dict[str, list[np.ndarray]] = {level: [] for level in LEVELS}
    try:
        with torch.inference_mode():
            for start in range(0, len(flat), BATCH):
                parts = [policy.batch(o, scenes.instruction, embodiment) for o in flat[start : start + BATCH]]
                batch = {k: torch.cat([p[k] for p in parts]) for k in ("image_t", "camera_mask", "state")}
                res = backbone(
                    batch["image_t"], batch["camera_mask"], [scenes.instruction] * len(parts), batch["state"]
                )
                # the image encoder ran on the present cameras of the filled slots, (sample, slot)-major
                mask = batch["camera_mask"][:, res.slots]
                k = int((res.slots == slot).nonzero()[0, 0])
                rows = (mask.flatten().cumsum(0) - 1).view(mask.shape)[:, k]
                n_img = model.cfg.image.tokens
                out["stem"].append(caught["stem"][rows].numpy())
                out["tokens"].append(caught["tokens"][rows].numpy())
                out["backbone"].append(res.final[:, k * n_img : (k + 1) * n_img].numpy())
    finally:
        for h in hooks:
            h.remove()
    e, f = len(scenes.observations), len(scenes.observations[0])
    return {level: np.concatenate(v).reshape(e, f, *v[0].shape[1:]) for level, v in out.items()}


def probe_policy(policy, scenes: Scenes, embodiment: str = "ur5e", camera: str = "front") -> dict[str, dict]:
    """{"LEVEL mean|flat": {dims, between_fraction, r2 [x, y], alphas}} of one policy on ``scenes``."""
    from xr1cli.models.linear_probe import between_episode_fraction, loeo_ridge_r2

    result = {}
    for level, acts in front_features(policy, scenes, embodiment, camera).items():
        for pooling, x in (("mean", acts.mean(axis=2)), ("flat", acts.reshape(*acts.shape[:2], -1))):
            fit, at_reset = loeo_ridge_r2(x, scenes.targets), loeo_ridge_r2(x[:, :1], scenes.targets)
            result[f"{level} {pooling}"] = {
                "dims": int(x.shape[-1]),
                "between_fraction": between_episode_fraction(x),
                "r2": list(fit.r2),
                "r2_reset": list(at_reset.r2),
                "alphas": list(fit.alphas),
            }
    return result


def probe_checkpoints(checkpoints: list[Path], scenes: Scenes, untrained: bool = True) -> dict[str, dict]:
    """{name: probe_policy(...)} for ``untrained`` (from the first checkpoint's config) and each checkpoint."""
    import torch

    from xr1cli.policy import Policy

    torch.set_num_threads(1)  # small convolutions on a shared machine: one thread is not slower
    policies = [("untrained", lambda: untrained_policy(checkpoints[0]))] if untrained else []
    policies += [(str(c), lambda c=c: Policy.from_checkpoint(c)) for c in checkpoints]
    return {name: probe_policy(make(), scenes) for name, make in policies}


def table(results: dict[str, dict]) -> str:
    lines = ["| checkpoint | features | dims | between episodes | R^2 x, y (all frames) | R^2 x, y (reset) |",
             "|---|---|---|---|---|---|"]  # fmt: skip
    for name, levels in results.items():
        for feat, r in levels.items():
            (ax, ay), (rx, ry) = r["r2"], r["r2_reset"]
            lines.append(f"| {name} | {feat} | {r['dims']} | {100 * r['between_fraction']:.1f} % | "
                         f"{ax:+.2f}, {ay:+.2f} | {rx:+.2f}, {ry:+.2f} |")  # fmt: skip
    return "\n".join(lines)


def tiny_checkpoint(root: Path) -> Path:
    """Two recorded press_button episodes and two pretraining steps of the tiny preset (no stage 1)."""
    from benchmarks._xr1 import in_process, xr1

    data, out = root / "data", root / "tiny"
    with in_process():
        xr1("record", "--robot", "ur5e", "--task", "press_button", "--teleop", "scripted", "--episodes", 2,
            "--camera-size", 32, "--out", data)  # fmt: skip
        xr1("pretrain", "--data", data, "--uvmc", "none", "--preset", "tiny", "--steps", 2, "--out", out,
            "--no-progress")  # fmt: skip
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--checkpoint", type=Path, action="append", default=[], help="a policy checkpoint (repeatable)")
    ap.add_argument("--seeds", type=int, default=60, help=f"episodes: seeds {PROBE_SEED}..")
    ap.add_argument("--frames", type=int, default=4, help="frames per episode (the first at reset)")
    ap.add_argument("--out", type=Path, help="write the results as JSON")
    ap.add_argument("--smoke", action="store_true", help="a tiny checkpoint in a temporary folder, 4 seeds")
    a = ap.parse_args(argv)
    if not a.smoke and not a.checkpoint:
        ap.error("give at least one --checkpoint (or --smoke)")
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        checkpoints = [tiny_checkpoint(Path(tmp))] if a.smoke else a.checkpoint
        seeds, frames = (4, 2) if a.smoke else (a.seeds, a.frames)
        scenes = render_scenes("ur5e", "press_button", "button", range(PROBE_SEED, PROBE_SEED + seeds), frames, 96)
        results = probe_checkpoints(checkpoints, scenes)
    wall = time.perf_counter() - start
    print(table(results))
    print(f"{seeds} episodes x {frames} frames, press_button on ur5e, front camera; {wall:.0f} s")
    if a.out is not None:
        report = {"task": "press_button", "robot": "ur5e", "camera": "front", "target": "button xy [m]",
                  "seeds": [PROBE_SEED, PROBE_SEED + seeds - 1], "frames": frames, "wall_s": wall,
                  "checkpoints": results}  # fmt: skip
        a.out.write_text(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
