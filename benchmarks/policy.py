"""Policy benchmark: chunk latency per inference engine against this CPU's floor, training throughput, memory.

    .venv/bin/python benchmarks/policy.py [--preset cpu] [--threads 1,2] [--engines eager,onnx] [--repeats 30]

**The floor.** The chunk's FLOPs (all of them, attention included: ``torch.utils.flop_counter``) over this CPU's
sustained float32 matmul rate (a 1024^3 matmul in a hot loop, per thread count): what one chunk would cost if
nothing but its arithmetic ran, at the best speed this CPU's GEMM reaches. Each engine's chunk time is printed
as a multiple of it. Beside it, the rate at *the shapes the policy uses*: every dense kernel one chunk runs
(linear layers, convolutions, attention: recorded from an eager ``predict_chunk`` with their exact tensors) is
replayed back to back with torch's kernels; their FLOPs over their time (per-call costs included) is what those
kernels reach at 51-67 rows, well under the large-matmul rate, and the chunk's FLOPs over it is a second,
looser floor ("at shapes").

**Latency** is the full ``Policy.predict_chunk`` path (two 96 x 96 cameras resized to the trained size, state
normalization, backbone once, 10 Euler steps with the cached prefix (``--action-head regression``: one pass),
un-normalization) for a ur5e-shaped embodiment, per engine (``eager``: PyTorch; ``onnx``: ONNX Runtime,
``xr1cli/models/policy/engine.py``; ``onnx+spin``: the same with its idle worker threads spinning, at two threads
and more) and thread count, interleaved over ``--rounds`` so that a change in the machine's load hits every
configuration alike; median and p99 over all rounds, and the median CPU time of the process per chunk (every
thread's; on one thread it is the chunk's cost whatever else runs), beside LeRobot ACT's chunk time on this
machine type (quoted: LeRobot is not installed here). Training throughput is one optimizer step of
pretraining (policy forward/backward + the frozen stage-1 target encoding of the matching stage-1 preset);
``--train-steps 0`` skips it. Weights are random: speed does not depend on them.

The CLI's OpenMP spin cap (``xr1cli.cli.OMP_SPIN``) is applied before torch loads, as for ``xr1 deploy``.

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

os.environ.setdefault("GOMP_SPINCOUNT", "1000")  # xr1cli.cli.OMP_SPIN, before torch loads OpenMP

import numpy as np  # noqa: E402
import torch  # noqa: E402

ACT_MS = 35.7  # LeRobot ACT's chunk (predict_action_chunk), two threads, the same 2-core machine type [ms]


def dense_calls(fn) -> list[tuple]:
    """(op, args, kwargs) of every matmul-like, attention and convolution kernel ``fn()`` runs."""
    from torch.utils._python_dispatch import TorchDispatchMode

    aten = torch.ops.aten  # inference mode dispatches linear and conv2d whole; training decomposes them
    ops = {aten.linear.default, aten.conv2d.default, aten.scaled_dot_product_attention.default, aten.addmm.default,
           aten.mm.default, aten.bmm.default, aten.convolution.default}  # fmt: skip
    calls: list[tuple] = []

    class Recorder(TorchDispatchMode):
        def __torch_dispatch__(self, func, types, args=(), kwargs=None):
            kwargs = kwargs or {}
            if func in ops:
                calls.append((func, args, kwargs))
            return func(*args, **kwargs)

    with Recorder():
        fn()
    return calls


def throughput(calls: list[tuple], threads: int, min_s: float = 0.02) -> float:
    """Sustained GFLOP/s of ``calls`` replayed in a hot loop at ``threads`` threads (each distinct call timed)."""
    from torch.utils.flop_counter import FlopCounterMode

    torch.set_num_threads(threads)
    groups: dict[tuple, list] = {}
    for func, args, kwargs in calls:
        key = (str(func), *[(a.shape, a.stride()) if isinstance(a, torch.Tensor) else repr(a) for a in args])
        groups.setdefault(key, [func, args, kwargs, 0])[3] += 1
    flops = seconds = 0.0
    with torch.inference_mode():  # the recorded tensors themselves: the same shapes, strides and values
        for func, args, kwargs, count in groups.values():
            with FlopCounterMode(display=False) as fc:
                func(*args, **kwargs)
            n = max(1, int(min_s / max(_time(func, args, kwargs, 3), 1e-7)))
            flops += count * fc.get_total_flops()
            seconds += count * _time(func, args, kwargs, n)
    return flops / seconds / 1e9


def _time(func, args, kwargs, n: int) -> float:
    func(*args, **kwargs)
    t = time.perf_counter()
    for _ in range(n):
        func(*args, **kwargs)
    return (time.perf_counter() - t) / n


def big_matmul(threads: int, n: int = 1024) -> float:
    """GFLOP/s of an n^3 float32 matmul: the CPU's large-GEMM rate, for reference."""
    torch.set_num_threads(threads)
    a, b = torch.randn(n, n), torch.randn(n, n)
    reps = max(1, int(0.2 / max(_time(torch.mm, (a, b), {}, 2), 1e-6)))
    return 2 * n**3 / _time(torch.mm, (a, b), {}, reps) / 1e9


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--preset", default="cpu")
    ap.add_argument("--threads", default="1,2", help="comma-separated thread counts")
    ap.add_argument("--engines", default="eager,onnx", help="comma-separated inference engines")
    ap.add_argument("--repeats", type=int, default=30, help="chunks per configuration and round")
    ap.add_argument("--rounds", type=int, default=3, help="interleaved rounds over the configurations")
    ap.add_argument("--train-steps", type=int, default=5, help="0: no training measurement")
    ap.add_argument("--action-head", default=None, help="flow | regression (default: the preset's)")
    ap.add_argument("--smoke", action="store_true", help="tiny preset, 2 repeats, 1 step: does it still run")
    args = ap.parse_args()
    if args.smoke:
        args.preset, args.threads, args.repeats, args.rounds, args.train_steps = "tiny", "1", 2, 1, 1
    thread_counts = [int(t) for t in args.threads.split(",")]
    engines = args.engines.split(",")

    from torch.utils.flop_counter import FlopCounterMode

    from xr1cli.data.stats import DatasetStats, Moments
    from xr1cli.models.flow import sample_time
    from xr1cli.models.policy.config import get_policy_preset
    from xr1cli.models.policy.engine import OnnxEngine, check_engine
    from xr1cli.models.policy.language import build_vocabulary
    from xr1cli.models.policy.model import XR1Policy
    from xr1cli.models.presets import get_preset
    from xr1cli.models.uvmc import UVMCModel
    from xr1cli.policy import Policy
    from xr1cli.records import describe_machine
    from xr1cli.robots.description import load_robot
    from xr1cli.robots.interface import Observation
    from xr1cli.train.synthetic import synthetic_batch

    for e in engines:
        check_engine(e)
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
    rng = np.random.default_rng(0)
    obs = Observation(
        {c: rng.integers(0, 256, (96, 96, 3), dtype=np.uint8) for c in ("front", "wrist")},
        rng.uniform(-1, 1, 6),
        np.array([0.5]),
        0.0,
    )
    instruction = "put the red cube on the green pad"
    device = torch.device("cpu")
    eager = Policy(model, {"robots": robots}, stats, device, None)

    def chunk(policy: Policy, seed: int = 0) -> np.ndarray:
        return policy.predict_chunk(obs, instruction, "ur5e", seed=seed)

    torch.set_num_threads(1)
    model.requires_grad_(False)  # the FLOP counter's module hooks trip over parameters that require grad
    with FlopCounterMode(display=False) as fc:
        reference = chunk(eager)
    gflop = fc.get_total_flops() / 1e9
    calls = dense_calls(lambda: chunk(eager))
    policies: dict[tuple[str, int], Policy] = {}
    configs = [(e, t) for e in engines for t in thread_counts]
    if "onnx" in engines:  # idle worker threads spinning: matters with two threads only
        configs += [("onnx+spin", t) for t in thread_counts if t > 1]
    for e, t in configs:
        policy = Policy(model, {"robots": robots}, stats, device, None, engine=e.split("+")[0])
        if e.startswith("onnx"):
            policy.engine = OnnxEngine(model, threads=t, spin=e.endswith("+spin"))
        torch.set_num_threads(t)
        diff = float(np.abs(chunk(policy) - reference).max())  # builds an engine's graphs: not timed
        policies[e, t] = policy
        if diff > 1e-4:
            print(f"warning: {e} at {t} threads differs from eager by {diff:.2e}")

    times: dict[tuple[str, int], list[float]] = {k: [] for k in policies}
    cpu: dict[tuple[str, int], list[float]] = {k: [] for k in policies}  # process CPU time, every thread
    for r in range(args.rounds):
        for (e, t), policy in policies.items():
            torch.set_num_threads(t)
            for i in range(3):
                chunk(policy, i)
            for i in range(args.repeats):
                start, start_cpu = time.perf_counter(), time.process_time()
                chunk(policy, r * args.repeats + i)
                times[e, t].append(time.perf_counter() - start)
                cpu[e, t].append(time.process_time() - start_cpu)
    load = os.getloadavg()[0]
    print(f"machine: {describe_machine()}")  # the host generation changes the figures
    print(f"preset {cfg.name}: {n_params / 1e6:.2f}M parameters; load average {load:.1f} after the latency runs")
    passes = f"{cfg.expert.flow_steps} flow steps" if cfg.action_head == "flow" else "one regression pass"
    print(f"one chunk (H={cfg.chunk}, 2 cameras 96x96 -> {cfg.image.image_size}, {passes}): {gflop:.3f} GFLOP")
    floors, shaped = {}, {}
    for t in thread_counts:
        peak, rate = big_matmul(t, 256 if args.smoke else 1024), throughput(calls, t, 0.002 if args.smoke else 0.02)
        floors[t], shaped[t] = gflop / peak, gflop / rate
        print(
            f"  {t} thread(s): matmul {peak:.1f} GFLOP/s -> floor {floors[t] * 1e3:.1f} ms; the policy's "
            f"{len(calls)} dense kernels replayed: {rate:.1f} GFLOP/s -> {shaped[t] * 1e3:.1f} ms at shapes"
        )
    n = args.rounds * args.repeats
    print(f"chunk latency, {n} chunks per row ({args.rounds} interleaved rounds):")
    print(
        f"  {'engine':<12} {'threads':>7} {'median':>9} {'p99':>9} {'x floor':>8} {'x at shapes':>12} "
        f"{'actions/s':>10} {'CPU time':>9}"
    )
    for (e, t), ts in times.items():
        med, p99 = statistics.median(ts), float(np.percentile(ts, 99))
        print(
            f"  {e:<12} {t:>7} {med * 1e3:>7.1f}ms {p99 * 1e3:>7.1f}ms {med / floors[t]:>7.2f}x "
            f"{med / shaped[t]:>11.2f}x {cfg.chunk / med:>10,.0f} {statistics.median(cpu[e, t]) * 1e3:>7.1f}ms"
        )
    print(f"  {'LeRobot ACT':<12} {2:>7} {ACT_MS:>7.1f}ms {'-':>9} {'-':>8} {'-':>12} {'-':>10}  (quoted, not re-run)")
    if args.train_steps <= 0:
        print(f"peak memory (max RSS): {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")
        return
    torch.set_num_threads(max(thread_counts))
    model.requires_grad_(True)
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
