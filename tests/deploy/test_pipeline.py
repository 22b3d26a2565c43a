"""`xr1 demo` and `xr1 bench` as pipelines of xr1 commands: end to end with tiny models, and resumable."""

import json

import numpy as np
import pytest

from tests.cli.helpers import run_cli
from xr1cli.benchsuite import BenchPlan, collect, markdown, run_bench
from xr1cli.pipeline import cli, record_step, training_done


def test_cli_builds_argv():
    assert cli("deploy", "--realtime", robot="ur5e", data=["a", "b"], eval_seed=3) == (
        "deploy", "--realtime", "--robot", "ur5e", "--data", "a", "--data", "b", "--eval-seed", "3",
    )  # fmt: skip


def test_interrupted_recording_is_redone_and_a_finished_one_skipped(tmp_path):
    folder = tmp_path / "episodes"
    folder.mkdir()
    (folder / "half.mcap.part").write_text("x")
    step = record_step("rec", (), folder)
    assert not step.done() and not folder.exists()
    folder.mkdir()
    (folder / "a.mcap").write_text("x")
    step.after()
    assert step.done()


def test_training_done_reads_the_saved_step(tmp_path):
    assert not training_done(tmp_path)
    (tmp_path / "config.json").write_text(json.dumps({"train": {"steps": 10}}))
    (tmp_path / "training_state").mkdir()
    (tmp_path / "training_state" / "state.json").write_text(json.dumps({"step": 5}))
    assert not training_done(tmp_path)
    (tmp_path / "training_state" / "state.json").write_text(json.dumps({"step": 10}))
    assert training_done(tmp_path)


@pytest.mark.slow
def test_demo_quick_runs_end_to_end_and_resumes(tmp_path):
    r = run_cli("demo", "--quick", "--from-scratch", "--out", str(tmp_path))
    assert r.code == 0, r.err
    results = json.loads((tmp_path / "deploy" / "results.json").read_text())
    assert results["aggregate"]["episodes"] == 2
    assert results["engine"] == "eager"  # what computed the chunks is in the results
    assert "unseen seeds succeeded" in (tmp_path / "summary.md").read_text()
    again = run_cli("demo", "--quick", "--from-scratch", "--out", str(tmp_path))
    assert again.code == 0 and again.out.count("already done") == 4


@pytest.mark.slow
def test_bench_table_for_a_tiny_suite(tmp_path):
    plan = BenchPlan(
        pairs=(("ur5e", "press_button"),), episodes=2, codes_steps=5, pretrain_steps=5, finetune_steps=5,
        eval_episodes=2, preset="tiny", ablations=True, train_seeds=(0, 1),
    )  # fmt: skip
    lines = []
    run_bench(plan, tmp_path, jobs=2, log=lines.append)  # the two training seeds side by side, one process each
    assert any("training seed 1 finished" in line for line in lines)
    assert "stage 3" in (tmp_path / "logs" / "seed-0.log").read_text()
    table = collect(plan, tmp_path)
    assert set(table["methods"]) == {"XR-1", "baseline (no UVMC)", "baseline + stage-1 expert", "XR-1 motion-only",
                                     "XR-1 vision-only", "XR-1 w/o alignment", "XR-1 DT"}  # fmt: skip
    control = json.loads((tmp_path / "baseline-stage-1-expert" / "seed-0" / "pretrain" / "config.json").read_text())
    assert control["model"]["uvmc"] == "none" and control["objective"]["uvmc_loss"] is False
    assert control["init"]["from"].endswith("codes-seed-0") and "expert <- motion decoder" in control["init"]["parts"]
    base = json.loads((tmp_path / "baseline-no-uvmc" / "seed-1" / "pretrain" / "config.json").read_text())
    assert base["model"]["uvmc"] == "none" and base["train"]["seed"] == 1
    dt = json.loads((tmp_path / "xr-1-dt" / "seed-0" / "finetune-ur5e-press_button" / "config.json").read_text())
    assert dt["init"]["from"].endswith("codes-seed-0") and dt["objective"]["uvmc_loss"] is True
    assert dt["train"]["steps"] == 10 and not (tmp_path / "xr-1-dt" / "seed-0" / "pretrain").exists()
    row = table["methods"]["XR-1"]
    assert row["pairs"]["ur5e/press_button"]["episodes"] == 4 and set(row["per_seed"]) == {"0", "1"}
    lo, hi = row["minus_baseline"]["ci95"]
    assert lo <= row["minus_baseline"]["mean"] <= hi
    md = markdown(table)
    assert md.count("| XR-1 |") == 2  # success % and closest approach
    assert "paired bootstrap" in md
    reach = row["pairs"]["ur5e/press_button"]["median_reach_mm"]
    assert reach is not None and reach > 0


def test_paired_difference_interval():
    from xr1cli.benchsuite import paired_difference

    a = np.array([[1, 1, 1, 0] * 25, [1, 1, 0, 1] * 25], dtype=float)  # 75 %
    b = np.array([[1, 0, 0, 0] * 25, [0, 1, 0, 0] * 25], dtype=float)  # 25 %
    mean, lo, hi = paired_difference(a, b)
    assert mean == pytest.approx(0.5) and 0.3 < lo < 0.5 < hi < 0.7
    same = paired_difference(a, a)
    assert same == (0.0, 0.0, 0.0)


def test_the_base_demo_trains_each_task_at_its_measured_budget(tmp_path):
    from xr1cli.cli.demo import BASE_BUDGETS, DemoPlan, demo_steps

    plan = DemoPlan.from_base(tmp_path / "base", "pick_place")
    budget = BASE_BUDGETS["pick_place"]
    assert (plan.task, plan.episodes, plan.finetune_steps) == ("pick_place", budget.episodes, budget.finetune_steps)
    argv = {step.name: " ".join(step.argv) for step in demo_steps(plan, tmp_path / "out")}
    assert f"--episodes {budget.episodes}" in argv["record demonstrations"]
    assert f"--steps {budget.finetune_steps}" in argv["stage 3: finetune the base model"]
    assert "--chunking guided:10" in argv["deploy in simulation"]
    # the stem stays frozen only where that was measured harmless: press_button, not pick_place's grasp
    assert "--freeze-stem" not in argv["stage 3: finetune the base model"]
    press = {s.name: " ".join(s.argv) for s in demo_steps(DemoPlan.from_base(tmp_path / "b", "press_button"), tmp_path)}
    assert "--freeze-stem" in press["stage 3: finetune the base model"]
    from xr1cli.sim.tasks import task_names

    assert sorted(BASE_BUDGETS) == sorted(task_names())  # a task added to the library needs a measured budget
