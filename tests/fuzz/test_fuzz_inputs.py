"""Fuzzed inputs: damaged episode files and checkpoint folders end in one line and exit 1 (or 0/2 where the input
stayed valid), never a traceback; random frames on the CAN bus never raise in the servo cycle.

Every test has a fixed, small number of examples (derandomized: the same inputs in every run), so the whole set
stays well under a minute. ``run_cli`` runs the CLI in-process: anything but an XR1Error escapes it and fails the
test with its traceback.
"""

from __future__ import annotations

import os
import pickle
import shutil
from pathlib import Path

import can
import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, example, given, settings
from hypothesis import strategies as st

from tests.cli.helpers import run_cli
from tests.data.disk import error_lines
from tests.hardware.simbus import SimMotor, SimTransport, motors, run
from tests.train.episodes import write_dataset, write_square_episode
from xr1cli.errors import CheckpointError

GOLDEN = Path(__file__).resolve().parents[1] / "data" / "golden" / "v1_episode.mcap"
FUZZ = settings(
    derandomize=True,
    deadline=None,
    phases=(Phase.explicit, Phase.generate),  # no shrinking: a failing example is printed as found, in seconds
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


def mutations(size: int) -> st.SearchStrategy:
    """(kind, parameters) of a damage to a file of ``size`` bytes: truncate, flip bytes, delete or repeat a span."""
    at = st.integers(0, max(size - 1, 0))
    return st.one_of(
        st.tuples(st.just("truncate"), at),
        st.tuples(st.just("flip"), st.lists(st.tuples(at, st.integers(0, 255)), min_size=1, max_size=8)),
        st.tuples(st.just("delete"), at, st.integers(1, 512)),
        st.tuples(st.just("repeat"), at, st.integers(1, 512), at),
    )


def damage(data: bytes, mutation: tuple) -> bytes:
    kind, *p = mutation
    if kind == "truncate":
        return data[: p[0]]
    if kind == "flip":
        out = bytearray(data)
        for offset, value in p[0]:
            out[offset % len(out)] = value
        return bytes(out)
    if kind == "delete":
        return data[: p[0]] + data[p[0] + p[1] :]
    start, length, where = p  # repeat: splice a copy of data[start:start+length] in at `where`
    return data[:where] + data[start : start + length] + data[where:]


def assert_one_line(r, ok: tuple[int, ...] = (0,)) -> None:  # noqa: ANN001 - tests.cli.helpers.Result
    assert "Traceback" not in r.err
    errors = error_lines(r.err)
    assert r.code in (1, *ok), (r.code, r.err)
    assert len(errors) == (0 if r.code == 0 else 1), r.err
    if r.code:
        assert "\n" not in errors[0]


# -- episodes ---------------------------------------------------------------------------------------------------
@settings(FUZZ, max_examples=60)
@given(mutation=mutations(GOLDEN.stat().st_size))
@example(mutation=("flip", [(185, 0), (168, 17), (241, 0), (424, 12)]))  # found: a metadata key not UTF-8
@example(mutation=("repeat", 5183, 320, 5183))  # found: a length field that overflows mcap's reader
def test_damaged_episodes_in_the_data_tools(tmp_path_factory, mutation) -> None:
    folder = tmp_path_factory.mktemp("ep")
    episode = folder / "x.mcap"
    episode.write_bytes(damage(GOLDEN.read_bytes(), mutation))
    assert_one_line(run_cli("data", "validate", str(episode), "--no-robot-check"))
    assert_one_line(run_cli("data", "info", str(folder)))
    assert_one_line(run_cli("data", "recover", str(episode), "--out", str(folder / "salvaged.mcap")))


@pytest.fixture(scope="module")
def training_episode(tmp_path_factory) -> bytes:
    return write_square_episode(tmp_path_factory.mktemp("sq"), seed=0, n=12, size=32).read_bytes()


@settings(FUZZ, max_examples=10)
@given(data=st.data())
def test_damaged_episodes_given_to_learn_codes(tmp_path_factory, training_episode, data) -> None:
    folder = tmp_path_factory.mktemp("lc")
    (folder / "data").mkdir()
    mutation = data.draw(mutations(len(training_episode)))
    (folder / "data" / "x.mcap").write_bytes(damage(training_episode, mutation))
    r = run_cli(
        "learn-codes", "--data", str(folder / "data"), "--out", str(folder / "run"), "--preset", "tiny",
        "--steps", "1", "--no-progress",
    )  # fmt: skip
    assert_one_line(r)


# -- checkpoints ------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def policy_checkpoint(tmp_path_factory) -> Path:
    """A tiny policy checkpoint (π0-style, no stage 1) trained one step: config.json, safetensors, stats.json."""
    root = tmp_path_factory.mktemp("policy")
    data = write_dataset(root / "ur5e", episodes=1, n=24)
    out = root / "run"
    r = run_cli(
        "pretrain", "--uvmc", "none", "--data", str(data), "--out", str(out), "--preset", "tiny", "--steps", "1",
        "--no-progress",
    )  # fmt: skip
    assert r.code == 0, r.err
    return out


def _deploy(checkpoint: Path, out: Path):  # noqa: ANN202
    # an unknown task: a checkpoint that loads ends in that one-line usage error (exit 2), quickly
    return run_cli(
        "deploy", "--checkpoint", str(checkpoint), "--robot", "ur5e", "--task", "no_such_task", "--out", str(out)
    )


def test_the_undamaged_checkpoint_loads(policy_checkpoint, tmp_path) -> None:
    r = _deploy(policy_checkpoint, tmp_path / "out")
    assert r.code == 2 and "unknown task 'no_such_task'" in r.err, r.err


@settings(FUZZ, max_examples=60)
@given(name=st.sampled_from(["config.json", "model.safetensors", "stats.json"]), data=st.data())
def test_damaged_checkpoints_given_to_deploy(tmp_path_factory, policy_checkpoint, name, data) -> None:
    folder = tmp_path_factory.mktemp("ck")
    ck = folder / "ck"
    shutil.copytree(policy_checkpoint, ck, ignore=shutil.ignore_patterns("training_state", "tensorboard"))
    original = (ck / name).read_bytes()
    (ck / name).write_bytes(damage(original, data.draw(mutations(len(original)))))
    assert_one_line(_deploy(ck, folder / "out"), ok=(2,))


class _RunsCode:
    """A pickle that would create a file when unpickled (the classic __reduce__ payload)."""

    marker = ""

    def __reduce__(self):  # noqa: ANN204
        return (os.mkdir, (self.marker,))


def test_loading_never_runs_code_from_a_checkpoint(policy_checkpoint, tmp_path) -> None:
    run = tmp_path / "run"
    shutil.copytree(policy_checkpoint, run)
    marker = tmp_path / "code-ran"
    _RunsCode.marker = str(marker)
    (run / "training_state" / "state.pt").write_bytes(pickle.dumps({"optimizer": _RunsCode()}))
    r = run_cli("pretrain", "--resume", "--out", str(run), "--steps", "2", "--no-progress")
    assert_one_line(r)
    assert r.code == 1 and "the training state is damaged or incompatible" in r.err
    assert not marker.exists()  # weights_only=True refused the payload
    from xr1cli.train.checkpoint import load_training_state

    with pytest.raises(CheckpointError):
        load_training_state(run)
    assert not marker.exists()


def test_every_torch_load_in_xr1cli_is_weights_only() -> None:
    import ast

    root = Path(__file__).resolve().parents[2] / "xr1cli"
    calls = []
    for path in root.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            # torch.load(...) and a bare load(...) with torch.load's keywords (from torch import load)
            name = ast.unparse(node.func) if isinstance(node, ast.Call) else ""
            keywords = {k.arg: ast.unparse(k.value) for k in getattr(node, "keywords", [])}
            if name == "torch.load" or (name == "load" and {"map_location", "weights_only"} & set(keywords)):
                calls.append((path.name, keywords))
    assert calls, "torch.load is used for the optimizer state"
    for name, kwargs in calls:
        assert kwargs.get("weights_only") == "True", (name, kwargs)


# -- the CAN bus ------------------------------------------------------------------------------------------------
frames = st.lists(
    st.tuples(st.integers(0, 0x7FF), st.binary(min_size=0, max_size=8), st.integers(0, 30)),
    min_size=1,
    max_size=60,
)


@settings(FUZZ, max_examples=100)
@given(junk=frames)
def test_random_frames_never_raise_in_the_servo_cycle(junk) -> None:
    """(id, bytes, cycle) frames of any id and length, many on the motors' own master ids, among real replies."""
    sim = [SimMotor(m) for m in motors(3)]
    ids = [m.config.master_id for m in sim]

    def inject(cycle: int, bus) -> None:  # noqa: ANN001
        transport: SimTransport = bus.transport
        for arb, data, at in junk:
            if at == cycle:
                arb = ids[arb % 3] if arb % 2 else arb  # half of them on a motor's master id
                msg = can.Message(arbitration_id=arb, data=data)
                transport._inbox.append((transport.now, next(transport._seq), msg))
        transport._inbox.sort(key=lambda e: (e[0], e[1]))

    bus, trip = run(sim, 40, on_cycle=inject)  # raising here would fail the test: the servo would trip
    assert bus.stats.cycles >= 40 or trip is not None


def test_random_frames_on_a_live_bus_leave_the_servo_running(tiny, tolerant_hw, emulator) -> None:
    from xr1cli.hardware.robot.backend import CanRobot, SafeState

    rng = np.random.default_rng(0)
    node = can.Bus(interface="virtual", channel=tolerant_hw.bus.channel, receive_own_messages=False)
    try:
        with CanRobot(tiny, tolerant_hw, emulator=emulator) as robot:
            masters = [m.master_id for m in tolerant_hw.motors]
            for k in range(600):
                arb = int(rng.choice(masters)) if k % 2 else int(rng.integers(0, 0x7FF))
                data = bytes(rng.integers(0, 256, size=int(rng.integers(0, 9)), dtype=np.uint8))
                node.send(can.Message(arbitration_id=arb, data=data, is_extended_id=False))
                if k % 20 == 0:
                    robot.act(np.zeros(3))
                    robot.observe()
            # junk that decodes as a fault or a disabled motor may trip it (a safe state); a raise would say this
            assert robot.state is not SafeState.DISABLED or "internal error" not in robot.reason, robot.reason
            assert robot._thread is not None and robot._thread.is_alive()
    finally:
        node.shutdown()
