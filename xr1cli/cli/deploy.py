"""`xr1 deploy`: run a policy (or a task's scripted expert) on a robot, closed loop, and measure it."""

from __future__ import annotations

from pathlib import Path

import typer

from xr1cli.cli import can_options, checks
from xr1cli.cli.common import console, not_available, plain_table
from xr1cli.cli.helptext import examples
from xr1cli.deploy.chunking import DEFAULT_CHUNKING
from xr1cli.errors import UsageError
from xr1cli.progress import TaskProgress


def _judge(value: str | None) -> str | None:
    from xr1cli.deploy.operator import JUDGES

    return checks.choice("judge", JUDGES)(value)


EVAL_SEED = 100_000  # xr1cli.deploy.evaluate.DEFAULT_EVAL_SEED, without importing it here (a test keeps them equal)

EXAMPLES = examples(
    (
        "Evaluate a fine-tuned policy on 50 unseen seeds in simulation",
        "xr1 deploy --checkpoint runs/finetune --task press_button --out eval",
    ),
    (
        "The task's scripted expert: the loop itself, no policy",
        "xr1 deploy --expert --robot ur5e --task pick_place --episodes 10",
    ),
    (
        "On emulated CAN motors in this process, the task's scene behind them",
        "xr1 deploy --checkpoint runs/finetune --task press_button --backend can --emulate --out can",
    ),
    (
        "Motors and scene emulated in another process (the second example of `xr1 hw emulate --help`)",
        (
            "xr1 deploy --checkpoint runs/finetune --task press_button --out eval-slcan --backend can",
            "--interface slcan --channel socket://127.0.0.1:7000 --emulator-control 127.0.0.1:7001",
        ),
    ),
)

BENCH_EXAMPLES = examples(
    ("The smoke suite, two seeds trained side by side", "xr1 bench --quick --jobs 2 --out bench_quick"),
    ("The standard suite without the ablations", "xr1 bench --no-ablations --out bench_out"),
)


def _engine(value: str) -> str:
    from xr1cli.models.policy.engine import ENGINES

    return checks.choice("inference engine", ENGINES)(value)


def register(app: typer.Typer) -> None:
    @app.command(
        help="Run a policy on a robot, closed loop: seeded episodes, results.json, rollouts, videos.", epilog=EXAMPLES
    )
    def deploy(
        checkpoint: Path | None = typer.Option(
            None,
            "--checkpoint",
            callback=checks.checkpoint,
            help="A stage-2 or stage-3 checkpoint folder; this or --expert is required.",
        ),
        expert: bool = typer.Option(False, "--expert", help="Run the task's scripted expert instead of a policy."),
        task: str = typer.Option(..., "--task", callback=checks.task, help="Task name (see `xr1 tasks list`)."),
        robot: str | None = typer.Option(
            None,
            "--robot",
            callback=checks.robot,
            show_default="the checkpoint's only robot",
            help="Robot (see `xr1 robots list`).",
        ),
        backend: str = typer.Option("sim", "--backend", callback=checks.backend, help="sim | can."),
        episodes: int = typer.Option(50, "--episodes", min=1, help="Number of seeded episodes."),
        seed: int = typer.Option(EVAL_SEED, "--seed", min=0, help="First evaluation seed S: episodes use S, S+1, …"),
        out: Path = typer.Option(Path("deploy_out"), "--out", help="Folder for results.json, rollouts/, videos/."),
        chunking: str = typer.Option(
            DEFAULT_CHUNKING,
            "--chunking",
            callback=checks.chunking,
            metavar="MODE[:K]",
            help="replan:K (execute K actions, re-plan) | guided:K (re-plan inpainted around the rest) | ensemble[:DECAY] | async:K.",
        ),
        noise_scale: float = typer.Option(
            1.0,
            "--noise-scale",
            min=0.0,
            help="A flow policy's start noise N(0, s^2 I): 1 as the paper samples, 0 deterministic (docs/policy.md).",
        ),
        flow_steps: int | None = typer.Option(
            None, "--flow-steps", min=1, show_default="the checkpoint's", help="A flow policy's Euler steps per chunk."
        ),
        engine: str = typer.Option(
            "eager",
            "--engine",
            callback=_engine,
            help="What runs the policy: eager (PyTorch) | onnx (ONNX Runtime, extra [onnx]: the same actions, faster; "
            "docs/policy.md).",
        ),
        perturb: str = typer.Option(
            "",
            "--perturb",
            callback=checks.perturbations,
            metavar="NAME,...",
            help="Comma-separated perturbations (paper Table 3).",
        ),
        realtime: bool = typer.Option(False, "--realtime", help="Pace the loop to the wall clock."),
        videos: int = typer.Option(3, "--videos", min=0, help="MP4 videos of the first N episodes."),
        video_height: int = typer.Option(
            480, "--video-height", min=120, max=2160, help="--backend sim: height of a filmed video [px] (4:3)."
        ),
        overwrite: bool = typer.Option(False, "--overwrite", help="Replace an earlier evaluation in --out."),
        interface: str | None = can_options.INTERFACE,
        channel: str | None = can_options.CHANNEL,
        hardware: Path | None = typer.Option(
            None, "--hardware", exists=True, dir_okay=False, help="--backend can: a hardware.toml."
        ),
        emulate: bool = typer.Option(
            False, "--emulate", help="--backend can: emulated motors in-process, driving the task's simulated scene."
        ),
        emulator_control: str | None = can_options.EMULATOR_CONTROL,
        judge: str | None = typer.Option(
            None,
            "--judge",
            callback=_judge,
            help="--backend can on real hardware: none (success not measured) | manual (ask y/n).",
        ),
    ) -> None:
        from xr1cli.deploy.evaluate import DeployConfig, evaluate, success_summary
        from xr1cli.deploy.sources import ExpertSource, PolicySource
        from xr1cli.deploy.targets import CanOptions, can_target, require_can_backend, reserve_core, sim_target

        if (checkpoint is None) == (not expert):
            raise UsageError("give exactly one of --checkpoint PATH or --expert")
        names = checks.split_names(perturb)
        require_can_backend(
            backend, interface=interface, channel=channel, hardware=hardware, emulate=emulate or None,
            emulator_control=emulator_control, judge=judge,
        )  # fmt: skip
        if backend == "can" and names:
            not_available("--perturb on --backend can", "perturbations recompile the scene; use --backend sim")
        _clear(out, overwrite)
        if expert:
            if robot is None:
                raise UsageError("--expert needs --robot")
            source, label, cameras, size = ExpertSource(), "scripted-expert", None, (96, 96)
        else:
            from xr1cli.policy import Policy, Sampling

            policy = Policy.from_checkpoint(checkpoint, engine=engine)
            robot = robot or _only(policy.embodiment_names, checkpoint)
            if robot not in policy.embodiment_names:
                raise UsageError(
                    f"checkpoint {checkpoint} was not trained on robot '{robot}'. "
                    f"Valid: {', '.join(policy.embodiment_names)}"
                )
            sampling = Sampling(noise_scale, flow_steps)
            source, label = PolicySource(policy, robot, sampling), str(checkpoint)
            side = policy.model.cfg.image.image_size
            cameras, size = tuple(policy.robots[robot]["cameras"]), (side, side)
        if not expert:
            _refuse_training_seeds(policy.config, robot, task, range(seed, seed + episodes))
        config = DeployConfig(
            task=task,
            episodes=episodes,
            seed=seed,
            out=out,
            chunking=chunking,
            perturb=names,
            realtime=realtime or backend == "can",  # motors (and the emulator's physics) run on the wall clock
            videos=videos,
            video_height=video_height,
            sampling=None if expert else sampling.to_json(),
            engine=None if expert else engine,
        )
        if not expert:
            # Rendering (and on CAN the servo and bus threads) needs a core of its own: with torch on every core,
            # a policy deployed in simulation here ran 10x slower (41.8 s vs 3.9 s for 3 episodes).
            reserve_core()
        if backend == "can":
            if expert and not (emulate or emulator_control):
                raise UsageError("--expert needs a scene it can read: --emulate or --emulator-control")
            options = CanOptions(hardware, interface, channel, emulate, emulator_control, judge)
            target = can_target(robot, task, options, camera_size=size, cameras=cameras)
        else:
            target = sim_target(robot, task, camera_size=size, cameras=cameras, perturb=names)
        table = plain_table("seed", "success", "steps", "ended by", "reach [mm]", "cycle p50 [ms]", "p99 [ms]")

        def show(result) -> None:
            table.add_row(
                str(result.seed),
                "–" if result.success is None else "yes" if result.success else "no",
                str(result.steps),
                result.stopped_by or "time limit",
                "–" if result.reach_mm is None else f"{result.reach_mm:.0f}",
                f"{result.timing['p50_ms']:.1f}",
                f"{result.timing['p99_ms']:.1f}",
            )
            mark = "?" if result.success is None else "[green]✓[/green]" if result.success else "[red]✗[/red]"
            console.print(f"  {mark} seed {result.seed}: {result.steps} steps", highlight=False)

        done: list[bool | None] = []
        # In a log, a line at a steady interval with the count so far and the ETA; a terminal has the ✓ lines.
        progress = TaskProgress(f"deploy {robot}/{task}", episodes, unit="episode", stream=console.file, bar=False)

        def episode_done(result) -> None:
            show(result)
            done.append(result.success)
            measured = all(s is not None for s in done)
            progress.update(len(done), successes=sum(bool(s) for s in done) if measured else "not measured")

        with target as t, progress:
            # In simulation a viewing camera films the first episodes at a size people watch (deploy/video.py).
            results = evaluate(
                t.robot, t.scene, source, config, source_label=label, backend=backend, on_episode=episode_done,
                film=t.film,
            )  # fmt: skip
        console.print(table)
        if results.success_measured:
            console.print(f"[bold]{task} on {robot}[/bold] ({label}): success {success_summary(results)}")
        else:
            console.print(
                f"[bold]{task} on {robot}[/bold] ({label}): success not measured on real hardware "
                "(no oracle; --judge manual asks y/n per episode)"
            )
        console.print(f"results: {out / 'results.json'}   rollouts: {out / 'rollouts'}   videos: {out / 'videos'}")

    @app.command(
        help="The paper's comparison in simulation: XR-1 vs the no-UVMC baseline (equal budgets, the same training "
        "and evaluation seeds) on a suite of robot x task pairs, with the paired difference and its 95 % interval. "
        "Suites: --quick (a smoke test), the standard one (2 training seeds x 50 eval seeds, all ablations), --full "
        "(every pairing; docs/bench.md).",
        epilog=BENCH_EXAMPLES,
    )
    def bench(
        out: Path = typer.Option(Path("bench_out"), "--out", help="Output folder (data, checkpoints, results)."),
        quick: bool = typer.Option(False, "--quick", help="The smoke suite."),
        full: bool = typer.Option(False, "--full", help="The full suite: every robot x task pairing."),
        ablations: bool = typer.Option(
            None,
            "--ablations/--no-ablations",
            show_default="the suite's",
            help="Also train the ablations: motion-only, vision-only, w/o alignment, DT.",
        ),
        seeds: int = typer.Option(
            None, "--seeds", min=1, show_default="the suite's", help="Training seeds per method."
        ),
        jobs: int = typer.Option(
            1,
            "--jobs",
            min=1,
            help="Training seeds run side by side, each in its own process with its own log (2 on a 2-core "
            "machine: one torch thread each).",
        ),
    ) -> None:
        import dataclasses
        import json

        from xr1cli.benchsuite import FULL, QUICK, STANDARD, collect, markdown, run_bench
        from xr1cli.pipeline import share_cores

        if quick and full:
            raise UsageError("--quick and --full: choose one suite")
        share_cores()  # every core, the OpenMP spin capped: docs/policy.md ("Training speed")
        plan = QUICK if quick else FULL if full else STANDARD
        plan = dataclasses.replace(
            plan,
            ablations=plan.ablations if ablations is None else ablations,
            train_seeds=plan.train_seeds if seeds is None else tuple(range(seeds)),
        )
        out.mkdir(parents=True, exist_ok=True)
        run_bench(plan, out, jobs, console.print)
        table = collect(plan, out)
        (out / "results.json").write_text(json.dumps(table, indent=2))
        (out / "results.md").write_text(markdown(table))
        console.print(markdown(table))
        console.print(f"results: {out / 'results.md'}, {out / 'results.json'}")


def _clear(out: Path, overwrite: bool) -> None:
    """An earlier evaluation in ``out`` is replaced only when asked: results are never lost by accident."""
    import shutil

    if not (out / "results.json").exists():
        return
    if not overwrite:
        raise UsageError(f"{out} holds an earlier evaluation (results.json); use another --out or --overwrite")
    for name in ("rollouts", "videos"):
        shutil.rmtree(out / name, ignore_errors=True)
    (out / "results.json").unlink()


def _only(names: list[str], checkpoint: Path | None) -> str:
    if len(names) != 1:
        raise UsageError(f"checkpoint {checkpoint} covers several robots; choose one with --robot: {', '.join(names)}")
    return names[0]


def training_seeds(config: dict, robot: str, task: str) -> set[int]:
    """Seeds of the (robot, task) episodes behind a checkpoint: its data and that of every run it started from."""
    import json

    from xr1cli.data.dataset import index_dataset

    seeds: set[int] = set()
    seen: set[str] = set()
    while config is not None:
        for folder in config.get("data", {}).get("dirs", []):
            if folder in seen or not Path(folder).is_dir():
                continue  # moved or deleted data cannot be checked
            seen.add(folder)
            for ep in index_dataset(folder, warn=False).episodes:
                if ep.meta.embodiment == robot and ep.meta.task == task:
                    seeds.add(int(ep.meta.seed))
        parent = (config.get("init") or {}).get("from")
        path = Path(parent) / "config.json" if parent else None
        config = json.loads(path.read_text()) if path is not None and path.is_file() else None
    return seeds


def _refuse_training_seeds(config: dict, robot: str, task: str, seeds: range) -> None:
    """Evaluating on a seed the policy was trained on would overstate its success: refuse."""
    used = training_seeds(config, robot, task)
    overlap = sorted(set(seeds) & used)
    if overlap:
        raise UsageError(
            f"seeds {overlap[0]}…{overlap[-1]} were used by the training data ({len(overlap)} of them); "
            f"choose --seed outside {min(used)}–{max(used)}"
        )
