"""The same policy on three backends, same seeds: `--backend sim`, `--backend can --emulate` (python-can virtual
bus, in-process emulator), and `--backend can --interface slcan` against `xr1 hw emulate --task` in another process
(socket:// + the emulator's side channel). Prints per backend: successes per seed, success rate, loop cycle times
(results.json timing), missed deadlines, wall time. For press_button it then measures the press depth: the scripted
expert's whole plan (not stopped at success) on the three paths in this process, the deepest press per seed. Not a
test.

    MUJOCO_GL=egl .venv/bin/python benchmarks/can_vs_sim.py                       # scripted expert, pick_place
    MUJOCO_GL=egl .venv/bin/python benchmarks/can_vs_sim.py --task press_button --episodes 4
    MUJOCO_GL=egl .venv/bin/python benchmarks/can_vs_sim.py --robot ur5e_dual --task press_button --no-expert \
        --checkpoint RUN --episodes 20                                             # a policy on the dual arm
    MUJOCO_GL=egl .venv/bin/python benchmarks/can_vs_sim.py --tiny                # + a tiny trained policy
    MUJOCO_GL=egl .venv/bin/python benchmarks/can_vs_sim.py --checkpoint RUN      # a policy of yours
    MUJOCO_GL=egl .venv/bin/python benchmarks/can_vs_sim.py --smoke               # press_button, 1 seed

The CAN runs use the robot's hardware.toml with timeouts widened for a shared 2-core machine (send/reply 20 ms, feedback
1 s, motor watchdog 1 s); gains, ids, motor types and the feed-forward are the file's (`--feedforward none` to
compare without it).

Its press_button rows found that the cap collided with its own base (~100 N to press; fixed in the task).

``--smoke``: the scripted expert on press_button (the shortest task) for 1 seed, the three backends and the press
depth: the test suite's check that the script still runs (numbers meaningless; ``--tiny`` is not part of it).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
XR1 = [str(Path(sys.executable).parent / "xr1")]


def tolerant_hardware(robot: str, folder: Path, feedforward: str | None = None) -> Path:
    text = (ROOT / "robots" / robot / "hardware.toml").read_text()
    for key, value in (("send_timeout", "0.02"), ("reply_timeout", "0.02"), ("feedback_timeout", "1.0")):
        text = re.sub(rf"^{key} = [0-9.]+", f"{key} = {value}", text, flags=re.M)
    text = re.sub(r"^can_timeout = \d+", "can_timeout = 20000", text, flags=re.M)
    if feedforward is not None:
        text = re.sub(r'^feedforward = "\w+"', f'feedforward = "{feedforward}"', text, flags=re.M)
    path = folder / f"{robot}-hardware.toml"
    path.write_text(text)
    return path


def deploy(args: list[str], out: Path) -> tuple[dict, float]:
    t = time.perf_counter()
    r = subprocess.run([*XR1, "deploy", *args, "--out", str(out), "--videos", "0"], capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"xr1 deploy {' '.join(args)} failed:\n{r.stdout[-3000:]}\n{r.stderr[-2000:]}")
    return json.loads((out / "results.json").read_text()), time.perf_counter() - t


def train_tiny(folder: Path, task: str, robot: str) -> Path:
    """3 scripted episodes, stage 1-3 with --preset tiny, 20 steps each (the `xr1 demo --quick` budget)."""
    data, codes, pre, fine = (folder / n for n in ("episodes", "codes", "pretrain", "finetune"))
    for cmd in (
        ["record", "--robot", robot, "--task", task, "--teleop", "scripted", "--episodes", "3", "--out", str(data)],
        ["learn-codes", "--data", str(data), "--out", str(codes), "--preset", "tiny", "--steps", "20"],
        [
            "pretrain",
            "--codes",
            str(codes),
            "--data",
            str(data),
            "--out",
            str(pre),
            "--preset",
            "tiny",
            "--steps",
            "20",
        ],
        ["finetune", "--data", str(data), "--out", str(fine), "--from", str(pre), "--steps", "20"],
    ):
        r = subprocess.run([*XR1, *cmd, "--no-progress"] if cmd[0] != "record" else [*XR1, *cmd], capture_output=True)
        if r.returncode != 0:
            raise SystemExit(f"xr1 {cmd[0]} failed:\n{r.stderr.decode()[-2000:]}")
    return fine


def compare(
    source: list[str], label: str, robot: str, task: str, episodes: int, seed: int, folder: Path, hw: Path
) -> None:
    common = [*source, "--robot", robot, "--task", task, "--episodes", str(episodes), "--seed", str(seed)]
    rows = []
    rows.append(("sim", *deploy(["--backend", "sim", *common], folder / f"{label}-sim")))
    can = ["--backend", "can", "--hardware", str(hw), *common]
    rows.append(("can virtual (in-process)", *deploy([*can, "--emulate"], folder / f"{label}-can-virtual")))
    emulator = subprocess.Popen(
        [*XR1, "hw", "emulate", "--robot", robot, "--task", task, "--hardware", str(hw), "--seconds", "3600"],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        lines = [emulator.stdout.readline() for _ in range(3)]  # type: ignore[union-attr]
        url = re.search(r"socket://127\.0\.0\.1:\d+", lines[1]).group(0)  # type: ignore[union-attr]
        control = re.search(r"--emulator-control (\S+)", lines[2]).group(1)  # type: ignore[union-attr]
        slcan = [*can, "--interface", "slcan", "--channel", url, "--emulator-control", control]
        rows.append(("can slcan (other process)", *deploy(slcan, folder / f"{label}-can-slcan")))
    finally:
        emulator.terminate()
        emulator.wait(10)
    print(f"\n{label}: {task} on {robot}, seeds {seed}..{seed + episodes - 1}")
    print(f"{'backend':28s} {'per seed':>14s} {'rate':>6s} {'CI95':>11s} {'p50 ms':>7s} {'p99 ms':>7s} "
          f"{'missed':>6s} {'steps':>6s} {'wall s':>7s}")  # fmt: skip
    for name, doc, wall in rows:
        agg = doc["aggregate"]
        per_seed = "".join("1" if e["success"] else "0" for e in doc["episodes"])
        lo, hi = agg["ci95"]
        print(
            f"{name:28s} {per_seed:>14s} {agg['success_rate']:6.2f} {lo:5.2f}-{hi:4.2f} {agg['cycle_p50_ms']:7.1f} "
            f"{agg['cycle_p99_ms']:7.1f} {agg['missed_deadlines']:6d} {agg['mean_steps']:6.0f} {wall:7.1f}"
        )


def _expert_depths(robot, scene, world, lock, seeds: range, realtime: bool) -> list[float]:  # noqa: ANN001
    """Run the scripted expert's whole plan (plus 5 steps) per seed through the one safety filter; the deepest press
    [m] of each.

    ``world``: the SimRobot whose physics holds the button, read under ``lock`` (the emulator's plant lock).
    """
    from xr1cli.deploy.sources import ExpertSource
    from xr1cli.robots.safety import ActionFilter

    depths = []
    safety = ActionFilter.for_robot(robot)
    for seed in seeds:
        episode = scene.reset(seed)
        obs = robot.observe()
        source = ExpertSource()
        source.start(robot, scene, episode, obs)
        safety.reset(obs.state(robot.description))
        deepest, extra, next_t = 0.0, 5, time.monotonic()
        for _ in range(episode.max_steps):
            robot.act(safety(source.predict(obs)[0]))
            if realtime:
                next_t += robot.control_period
                time.sleep(max(0.0, next_t - time.monotonic()))
            obs = robot.observe()
            with lock:
                deepest = max(deepest, world.task.depth(world.model, world.data))
            extra -= source._expert.done
            if extra < 0:
                break
        depths.append(deepest)
    return depths


def press_depths(robot: str, task: str, episodes: int, seed: int, hw: Path) -> None:
    """The deepest press per seed of the scripted expert on sim, CAN virtual and CAN slcan (in this process)."""
    from xr1cli.deploy.targets import CanOptions, can_target
    from xr1cli.hardware.config import load_hardware
    from xr1cli.hardware.emulation.damiao_emulator import Emulator
    from xr1cli.hardware.emulation.plant import MujocoPlant
    from xr1cli.hardware.emulation.scene_control import SceneServer
    from xr1cli.robots.description import load_robot
    from xr1cli.sim.backend import SimRobot
    from xr1cli.sim.task_scene import SimScene
    from xr1cli.sim.tasks.press_button import PRESS_SUCCESS

    d, seeds = load_robot(robot), range(seed, seed + episodes)
    hardware = load_hardware(d, hw)
    rows = []
    with SimRobot(d, task=task, render=False) as sim:
        depths = _expert_depths(sim, SimScene(sim), sim, contextlib.nullcontext(), seeds, realtime=False)
        rows.append(("sim", depths))
    with can_target(robot, task, CanOptions(hardware=hw, emulate=True), cameras=()) as t:
        oracle = t.scene.control  # the in-process emulator's scene: its world is read for the press depth
        depths = _expert_depths(t.robot, t.scene, oracle.sim, oracle.emulator.plant.lock, seeds, realtime=True)
        rows.append(("can virtual (in-process)", depths))
    with SimRobot(d, task=task, render=False) as world:
        world.reset(None)
        emulator = Emulator(d, hardware, plant=MujocoPlant.from_sim(world, d, hardware))
        with emulator:
            server = SceneServer(world, emulator)
            try:
                url = emulator.start_slcan(0)
                options = CanOptions(hardware=hw, interface="slcan", channel=url, emulator_control=server.address)
                with can_target(robot, task, options, cameras=()) as t:
                    depths = _expert_depths(t.robot, t.scene, world, emulator.plant.lock, seeds, realtime=True)
                    rows.append(("can slcan (socket://)", depths))
            finally:
                server.close()
    print(f"\npress depth [mm], scripted expert's whole plan, seeds {seed}..{seed + episodes - 1} "
          f"(success: >= {PRESS_SUCCESS * 1000:.0f} mm)")  # fmt: skip
    for name, depths in rows:
        mm = np.array(depths) * 1000
        per_seed = " ".join(f"{x:5.1f}" for x in mm)
        print(f"{name:28s} {per_seed}   pressed {int((mm >= PRESS_SUCCESS * 1000).sum())}/{len(mm)}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--robot", default="ur5e")
    p.add_argument("--task", default="pick_place")
    p.add_argument("--episodes", type=int, default=5)
    p.add_argument("--seed", type=int, default=100_000)
    p.add_argument("--checkpoint", type=Path, help="Also deploy this trained policy.")
    p.add_argument("--tiny", action="store_true", help="Also train and deploy a tiny policy (meaningless success).")
    p.add_argument("--no-expert", action="store_true")
    p.add_argument("--feedforward", choices=("gravity", "bias", "none"), help="Override hardware.toml's.")
    p.add_argument("--no-depth", action="store_true", help="Skip the press depth measurement (press_button).")
    p.add_argument("--smoke", action="store_true", help="press_button, 1 seed: does it still run")
    a = p.parse_args()
    if a.smoke:
        a.task, a.episodes = "press_button", 1
    with tempfile.TemporaryDirectory(prefix="xr1-can-vs-sim-") as tmp:
        folder = Path(tmp)
        hw = tolerant_hardware(a.robot, folder, a.feedforward)
        if not a.no_expert:
            compare(["--expert"], "scripted expert", a.robot, a.task, a.episodes, a.seed, folder, hw)
            if a.task == "press_button" and not a.no_depth:
                press_depths(a.robot, a.task, a.episodes, a.seed, hw)
        if a.tiny:
            checkpoint = train_tiny(folder / "tiny", a.task, a.robot)
            compare(["--checkpoint", str(checkpoint)], "tiny policy", a.robot, a.task, a.episodes, a.seed, folder, hw)
        if a.checkpoint is not None:
            compare(
                ["--checkpoint", str(a.checkpoint)], str(a.checkpoint), a.robot, a.task, a.episodes, a.seed, folder, hw
            )


if __name__ == "__main__":
    main()
