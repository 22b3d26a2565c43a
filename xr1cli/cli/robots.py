"""`xr1 robots list|show`: the robot library."""

from __future__ import annotations

import json

import typer

from xr1cli.cli.common import console, err_console, group, plain_table
from xr1cli.cli.helptext import examples
from xr1cli.errors import XR1Error
from xr1cli.robots.description import load_robot, robot_names


def register(app: typer.Typer) -> None:
    robots = group("The robot library: embodiments in robots/ (and $XR1_ROBOT_PATH).")

    @robots.command("list", help="List the robots (model: mjcf, or data for a data-only embodiment).")
    def list_() -> None:
        table = plain_table("name", "arms", "DoF", "action dim", "cameras", "rate [Hz]", "model")
        broken = []
        for name in robot_names():
            try:
                d = load_robot(name)
            except XR1Error as e:  # one broken folder hides no other robot
                broken.append(str(e))
                continue
            table.add_row(
                d.name,
                str(len(d.arms)),
                "+".join(str(a.dof) for a in d.arms),
                str(d.action_dim),
                ", ".join(d.camera_names),
                f"{d.control_hz:g}",
                "data" if d.data_only else "mjcf",
            )
        console.print(table)
        console.print("`xr1 robots show NAME` for one robot's joints, limits and sources.")
        for line in broken:
            err_console.print(f"invalid robot: {line}", highlight=False, markup=False, soft_wrap=True)

    @robots.command(
        help="Show one robot's description.",
        epilog=examples(
            ("Joints, limits, cameras and sources of the UR5e", "xr1 robots show ur5e"),
            ("A robot folder of your own, as JSON", "xr1 robots show ./my_robot --json"),
        ),
    )
    def show(
        name: str = typer.Argument(..., help="Robot name (see `xr1 robots list`) or a robot folder."),
        as_json: bool = typer.Option(False, "--json", help="Print machine-readable JSON."),
    ) -> None:
        d = load_robot(name)
        info = {
            "name": d.name,
            "title": d.title,
            "folder": str(d.folder),
            "mjcf": None if d.data_only else d.mjcf.name,
            "data_only": d.data_only,
            "control_hz": d.control_hz,
            "action_space": d.action_space,
            "action_frame": d.action_frame,
            "action_dim": d.action_dim,
            "action_names": list(d.action_names),
            "action_units": list(d.action_units),
            "state_names": list(d.state_names),
            "state_units": list(d.state_units),
            "arms": [
                {
                    "name": a.name,
                    "joints": list(a.joints),
                    "position_limits": [list(lim) for lim in a.position_limits],
                    "velocity_limits": list(a.velocity_limits),
                    "ee_site": a.ee_site,
                    "gripper": a.gripper.actuator,
                    "wrist_camera": a.wrist_camera,
                }
                for a in d.arms
            ],
            "cameras": [{"name": c.name, "role": c.role} for c in d.cameras],
            "kinematics_source": d.kinematics_source,
        }
        if as_json:
            print(json.dumps(info, indent=2))
            return
        console.print(f"[bold]{d.name}[/bold] — {d.title}")
        console.print(f"  folder: {d.folder}   control rate: {d.control_hz:g} Hz   action dim: {d.action_dim}")
        if d.data_only:
            frame = f" in frame {d.action_frame}" if d.action_frame else ""
            console.print(f"  data-only (no MJCF): action space {d.action_space}{frame}")
            table = plain_table("vector", "value", "unit")
            for vector, values in (("state", d.state), ("action", d.action)):
                for i, (value, unit) in enumerate(zip(values.names, values.units, strict=True)):
                    end = i == len(values.names) - 1
                    table.add_row(vector if i == 0 else "", value, unit, end_section=end)
            console.print(table)
            console.print("  cameras: " + ", ".join(f"{c.name} ({c.role})" for c in d.cameras))
            return
        console.print(f"  kinematics: {d.kinematics_source}")
        table = plain_table("arm", "joint", "limits [rad]", "max vel [rad/s]")
        for a in d.arms:
            for j, (lo, hi), v in zip(a.joints, a.position_limits, a.velocity_limits, strict=True):
                table.add_row(a.name, j, f"[{lo:+.3f}, {hi:+.3f}]", f"{v:.3f}")
            table.add_row(a.name, f"gripper ({a.gripper.actuator})", "0 open .. 1 closed", "", end_section=True)
        console.print(table)
        console.print("  cameras: " + ", ".join(f"{c.name} ({c.role})" for c in d.cameras))

    app.add_typer(robots, name="robots")
