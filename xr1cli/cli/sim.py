"""`xr1 sim snapshot`: render a robot in a task to a PNG."""

from __future__ import annotations

from pathlib import Path

import typer

from xr1cli.cli.common import console, group
from xr1cli.cli.helptext import examples


def register(app: typer.Typer) -> None:
    sim = group("MuJoCo simulation tools.")

    @sim.command(
        help="Render a robot in a task to a PNG.",
        epilog=examples(
            ("The UR5e at the drawer, from its first camera", "xr1 sim snapshot --robot ur5e --task open_drawer"),
            (
                "The wrist camera under a lighting perturbation",
                "xr1 sim snapshot --robot ur5e --camera wrist --perturb lighting --out wrist.png",
            ),
        ),
    )
    def snapshot(
        robot: str = typer.Option(..., "--robot", help="Robot name (see `xr1 robots list`) or folder."),
        task: str = typer.Option("pick_place", "--task", help="Task name (see `xr1 tasks list`)."),
        seed: int = typer.Option(0, "--seed", help="Reset seed: object poses, instruction, perturbations."),
        camera: str | None = typer.Option(
            None, "--camera", show_default="the robot's first", help="Camera name (see `xr1 robots show`)."
        ),
        out: Path = typer.Option(Path("snapshot.png"), "--out", help="PNG file to write."),
        width: int = typer.Option(320, "--width", min=8, max=4096, help="Image width [px]."),
        height: int = typer.Option(240, "--height", min=8, max=4096, help="Image height [px]."),
        perturb: str = typer.Option(
            "",
            "--perturb",
            metavar="NAME,...",
            help="Comma-separated perturbations: lighting, table, background, distractors, objects.",
        ),
    ) -> None:
        from xr1cli.robots.description import load_robot
        from xr1cli.sim.perturb import get_perturbations
        from xr1cli.sim.snapshot import render_views, write_png
        from xr1cli.sim.tasks import get_task, require_supported

        description = load_robot(robot)
        spec = get_task(task)
        require_supported(description, spec)
        cam = description.camera(camera).name if camera else description.camera_names[0]
        names = tuple(p.strip() for p in perturb.split(",") if p.strip())
        get_perturbations(names)
        image = render_views(description, task, seed, cameras=(cam,), size=(height, width), perturb=names)[cam]
        write_png(out, image)
        console.print(
            f"wrote {out} ({width}x{height}, robot {description.name}, task {task}, camera {cam}, seed {seed})"
        )

    @sim.command(
        help="Render every robot in a task from every camera to PNGs.",
        epilog=examples(("Every robot at the handover", "xr1 sim gallery --task handover --out gallery")),
    )
    def gallery(
        out: Path = typer.Option(Path("gallery"), "--out", help="Folder for the PNGs."),
        task: str | None = typer.Option(None, "--task", show_default="pick_place", help="Task name."),
        seed: int = typer.Option(0, "--seed", help="Reset seed."),
        width: int = typer.Option(320, "--width", min=8, max=4096, help="Image width [px]."),
        height: int = typer.Option(240, "--height", min=8, max=4096, help="Image height [px]."),
    ) -> None:
        from rich.table import Table

        from xr1cli.robots.description import load_robot, robot_names
        from xr1cli.sim.snapshot import render_views, write_png
        from xr1cli.sim.tasks import DEFAULT_TASK, get_task, supports

        name_of_task = task or DEFAULT_TASK
        spec = get_task(name_of_task)
        table = Table("robot", "task", "camera", "file")
        for name in robot_names():
            description = load_robot(name)
            if not supports(description, spec):
                continue
            for camera, image in render_views(description, name_of_task, seed, size=(height, width)).items():
                path = out / f"{name}_{name_of_task}_{camera}.png"
                write_png(path, image)
                table.add_row(name, name_of_task, camera, path.name)
        console.print(table)
        console.print(f"Snapshots ({width}x{height}) are in {out.resolve()}/")

    app.add_typer(sim, name="sim")
