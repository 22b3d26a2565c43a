"""`xr1 tasks list`: the task library and the robots each task is placed for."""

from __future__ import annotations

import typer

from xr1cli.cli.common import console, group, plain_table


def register(app: typer.Typer) -> None:
    tasks = group("The task library.")

    @tasks.command("list", help="List tasks and the robots each has.")
    def list_() -> None:
        from xr1cli.robots.description import load_robot, robot_names
        from xr1cli.sim.tasks import TASKS, supports

        robots = [load_robot(name) for name in robot_names()]
        table = plain_table("task", "arms", "limit [s]", "instruction", "robots")
        for name, task in TASKS.items():
            has = [r.name for r in robots if supports(r, task)]
            table.add_row(
                name, str(task.arms_required), f"{task.time_limit_s:g}", task.instructions[0], ", ".join(has) or "-"
            )
        console.print(table)

    app.add_typer(tasks, name="tasks")
