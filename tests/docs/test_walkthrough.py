"""docs/your-robot.md is real: every `xr1` command in it exists with the options it shows, and its steps run.

The walkthrough's own command lines are read from the page; the run test executes them in order at tiny sizes
(steps, episodes) in a temporary folder: a LeRobot import into a data-only robot and a fine-tune of the shipped base
on it, scripted recording, the base's stage 3, evaluation in simulation and on emulated CAN motors.
"""

from __future__ import annotations

import json
import re
import shlex
import shutil
from pathlib import Path

import pytest

from tests.cli.helpers import run_cli

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "your-robot.md"
GROUPS = {"data", "hw", "sim", "codes", "robots", "tasks"}  # commands with subcommands
# Not run here, with the reason: they wait for a person, real hardware, or a second process (their options are
# still checked against --help below; tests/hardware and tests/teleop run them against emulators).
NOT_RUN = {
    "--teleop keyboard": "waits for key presses",
    "--teleop leader": "paces emulated leader arms in real time (tests/teleop/test_leader_teleop.py)",
    "xr1 hw emulate": "a server process (tests/deploy/test_can_deploy.py runs it)",
    "--interface slcan": "needs the hw emulate process",
    "xr1 hw scan": "needs a CAN bus",
    "xr1 hw check": "needs a CAN bus",
    "--judge manual": "real hardware and an operator",
    "xr1 learn-codes": "the three stages run in tests/train",
    "xr1 pretrain": "the three stages run in tests/train",
    "--from runs/pretrain": "the three stages run in tests/train",
}


def commands() -> list[list[str]]:
    """Every `xr1 ...` line of the page's bash blocks, as argv (comments removed)."""
    lines = []
    for block in re.findall(r"```bash\n(.*?)```", DOC.read_text(), flags=re.DOTALL):
        for line in block.replace("\\\n", " ").splitlines():
            line = line.split("  #")[0].strip()
            if line.startswith("xr1 "):
                lines.append(shlex.split(line)[1:])
    return lines


def command_path(argv: list[str]) -> list[str]:
    return argv[:2] if argv[0] in GROUPS else argv[:1]


def test_the_page_has_the_walkthroughs_commands() -> None:
    paths = {" ".join(command_path(a)) for a in commands()}
    for needed in ("data import", "record", "finetune", "deploy", "hw template", "hw emulate", "robots show"):
        assert needed in paths, needed


@pytest.mark.parametrize("argv", commands(), ids=lambda a: " ".join(a)[:60])
def test_every_command_and_option_exists(argv: list[str]) -> None:
    path = command_path(argv)
    r = run_cli(*path, "--help")
    assert r.code == 0, r.err
    for option in (a.split("=")[0] for a in argv if a.startswith("--")):
        assert option in r.out, f"xr1 {' '.join(path)} has no {option}"


def tiny(argv: list[str], tmp: Path) -> list[str]:
    """The page's command at a test's size, on the shipped base of this checkout."""
    sizes = {"--steps": "2", "--episodes": "1"}
    out, skip = [], False
    for a in argv:
        if skip:
            skip = False
            continue
        if a in sizes:
            out += [a, "2" if argv[0] == "record" else sizes[a]]
            skip = True
        elif a.startswith("checkpoints/"):
            out.append(str(ROOT / a))
        else:
            out.append(a)
    if out[0] == "deploy":
        out += ["--videos", "0"]
        if "can" in out:
            out += ["--hardware", str(tmp / "tolerant.toml")]
    return out


def _tolerant_hardware(path: Path) -> None:
    """ur5e's hardware.toml with timeouts for a loaded 2-core test machine (as tests/deploy/test_can_deploy.py)."""
    text = (ROOT / "robots" / "ur5e" / "hardware.toml").read_text()
    for key, value in (("send_timeout", "0.02"), ("reply_timeout", "0.02"), ("feedback_timeout", "1.0")):
        text = re.sub(rf"^{key} = [0-9.]+", f"{key} = {value}", text, flags=re.M)
    path.write_text(re.sub(r"^can_timeout = \d+", "can_timeout = 20000", text, flags=re.M))


@pytest.mark.slow
def test_the_walkthrough_runs_at_tiny_sizes(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MUJOCO_GL", "egl")
    monkeypatch.setenv("XR1_ROBOT_PATH", str(tmp_path / "episodes" / "mine" / "robots"))
    shutil.copytree(ROOT / "tests" / "data" / "lerobot" / "v30_two_cams", tmp_path / "my_dataset")
    _tolerant_hardware(tmp_path / "tolerant.toml")
    ran = []
    for argv in commands():
        line = "xr1 " + " ".join(argv)
        if any(marker in line for marker in NOT_RUN) or argv[:2] == ["sim", "snapshot"]:
            continue
        r = run_cli(*tiny(argv, tmp_path))
        assert r.code == 0, f"{line}\n{r.err}"
        ran.append(" ".join(command_path(argv)))
    assert ran.count("finetune") == 2 and ran.count("deploy") == 2 and "data import" in ran

    for run in ("runs/mine", "runs/press_button"):  # what "What each output folder holds" says
        for name in ("config.json", "model.safetensors", "stats.json", "metrics.jsonl", "summary.md", "training_state"):
            assert (tmp_path / run / name).exists(), f"{run}/{name}"
        assert json.loads((tmp_path / run / "metrics.jsonl").read_text().splitlines()[-1])["step"] == 2
    for evaluation, backend in (("eval/sim", "sim"), ("eval/can-emulated", "can")):
        results = json.loads((tmp_path / evaluation / "results.json").read_text())
        assert results["schema"] == "xr1.deploy.results/1" and results["backend"] == backend
        assert results["aggregate"]["episodes"] == 1 and "ci95" in results["aggregate"]
        assert (tmp_path / evaluation / results["episodes"][0]["episode"]).is_file()  # the rollout episode
