"""Every script in benchmarks/ still runs: each one's ``--smoke`` mode, in a subprocess, as a user would start it.

A benchmark is run by hand, rarely, so nothing noticed when one stopped working (``benchmarks/policy.py`` raised
``KeyError: 'action_names'`` for weeks). Here each script runs its smoke mode: a few iterations at tiny sizes,
its numbers meaningless and never asserted (speed belongs in the benchmarks themselves, not in timed tests). The
scripts are found by glob, so a new script without a smoke mode fails here.
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "benchmarks"
SCRIPTS = sorted(p.name for p in BENCH.glob("*.py") if not p.name.startswith("_"))  # run_all skips _helpers too

# Scripts allowed to skip the smoke run, each with the reason it truly cannot run on a CPU-only test machine.
# Empty: every benchmark runs here. Add a name only with its reason, never to hide a failure.
OPT_OUT: dict[str, str] = {
    # runs in lerobot's own multi-GB environment (tests/data/lerobot/README.md), which CI does not install
    "lerobot_load.py": "needs the separate lerobot 0.4.4 virtual environment",
}

# Arguments after --smoke. run_all.py alone would run every other script's smoke mode a second time; one cheap
# script shows it passes --smoke through (test_run_all_passes_smoke_to_every_script checks all of them).
EXTRA_ARGS: dict[str, list[str]] = {"run_all.py": ["robot_tracking"]}

# Smoke runs of 20-45 s on the shared 2-core machine (`make test-fast` leaves them out): each runs whole `xr1`
# commands (record, train, deploy) that import torch and MuJoCo, or paces CAN episodes in real time.
SLOW = {
    "can_vs_sim.py", "corrections.py", "demo_learning.py", "demo_seeds.py", "learning_curve.py", "stage1_choosing.py", "stage1_phases.py",
    "uvmc_factors.py",
}  # fmt: skip

# Not a timing assertion: a script that ignores --smoke and starts its full benchmark must fail, not hang the suite.
TIMEOUT_S = 300


def _params() -> list:
    return [pytest.param(name, marks=[pytest.mark.slow] if name in SLOW else []) for name in SCRIPTS]


def _git_status() -> str | None:
    """Tracked changes and untracked files of the checkout (None outside a git checkout)."""
    if not (ROOT / ".git").exists():
        return None
    r = subprocess.run(["git", "status", "--porcelain"], cwd=ROOT, capture_output=True, text=True)
    return r.stdout if r.returncode == 0 else None


def test_the_lists_name_existing_scripts() -> None:
    """A renamed or deleted script must not leave a stale exemption behind."""
    for listed in (set(OPT_OUT), set(EXTRA_ARGS), SLOW):
        assert listed <= set(SCRIPTS), f"not in benchmarks/: {sorted(listed - set(SCRIPTS))}"
    assert len(SCRIPTS) >= 12, f"benchmarks/ holds fewer scripts than expected: {SCRIPTS}"


@pytest.mark.parametrize("name", SCRIPTS)
def test_every_script_has_a_smoke_flag(name: str) -> None:
    """Cheap and first: the flag is declared (the run below then shows it works)."""
    if name in OPT_OUT:
        pytest.skip(OPT_OUT[name])
    assert '"--smoke"' in (BENCH / name).read_text(), f"benchmarks/{name} has no --smoke mode"


@pytest.mark.parametrize("name", _params())
def test_smoke_run(name: str, tmp_path: Path) -> None:
    """``python benchmarks/NAME --smoke`` exits 0 and leaves nothing behind: not in its working folder, not in the
    temporary folder (it removes what it made there), not in the checkout."""
    if name in OPT_OUT:
        pytest.skip(OPT_OUT[name])
    work, tmp = tmp_path / "cwd", tmp_path / "tmp"
    work.mkdir()
    tmp.mkdir()
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p),
        "PYTHONDONTWRITEBYTECODE": "1",  # no __pycache__ written into the checkout by the run
        "TMPDIR": str(tmp),
        "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"),
        "OMP_NUM_THREADS": "1",
        "COLUMNS": "120",
    }
    before = _git_status()
    cmd = [sys.executable, str(BENCH / name), "--smoke", *EXTRA_ARGS.get(name, [])]
    try:
        r = subprocess.run(cmd, cwd=work, env=env, capture_output=True, text=True, timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired as e:
        pytest.fail(f"benchmarks/{name} --smoke ran past {TIMEOUT_S} s: is its smoke mode small?\n{e.stdout}")
    output = f"$ {' '.join(cmd)}\n--- stdout (end) ---\n{r.stdout[-4000:]}\n--- stderr (end) ---\n{r.stderr[-4000:]}"
    assert r.returncode == 0, output
    assert r.stdout.strip(), f"benchmarks/{name} --smoke printed nothing\n{output}"
    assert "Traceback" not in r.stderr, output
    assert not list(work.iterdir()), f"left in its working folder: {sorted(p.name for p in work.iterdir())}"
    # torch keeps its own kernel cache in the temporary folder (torchinductor_USER): not the script's output
    left = sorted(p.name for p in tmp.iterdir() if not p.name.startswith("torchinductor_"))
    assert not left, f"left in the temporary folder: {left}"
    assert _git_status() == before, "the smoke run changed the checkout"


def test_run_all_passes_smoke_to_every_script(monkeypatch: pytest.MonkeyPatch, capsys) -> None:  # noqa: ANN001
    """``run_all.py --smoke`` starts every other script with --smoke; without it, with no extra argument."""
    spec = importlib.util.spec_from_file_location("bench_run_all", BENCH / "run_all.py")
    run_all = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
    spec.loader.exec_module(run_all)  # type: ignore[union-attr]
    calls: list[list[str]] = []
    monkeypatch.setattr(run_all.subprocess, "call", lambda argv: calls.append(argv) or 0)
    others = [n for n in SCRIPTS if n != "run_all.py"]

    assert run_all.main(["--smoke"]) == 0
    assert [Path(c[1]).name for c in calls] == others
    assert all(c[2:] == ["--smoke"] for c in calls), calls

    calls.clear()
    assert run_all.main(["sim_step"]) == 0
    assert [(Path(c[1]).name, c[2:]) for c in calls] == [("sim_step.py", [])]

    monkeypatch.setattr(run_all.subprocess, "call", lambda argv: 1)
    assert run_all.main(["--smoke", "sim_step", "stage1"]) == 1
    assert "failed: sim_step, stage1" in capsys.readouterr().out
