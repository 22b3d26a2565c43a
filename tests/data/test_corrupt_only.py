"""Training on folders whose every episode is invalid: one line naming each file with the validator's reason, exit 1;
training never writes into its data folder; a recovered .part no longer fails validation."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.cli.helpers import run_cli
from tests.data.synth import robot_meta, write_episode
from tests.train.episodes import write_square_episode
from xr1cli.data.episode import EpisodeWriter


@pytest.fixture(autouse=True)
def _cache(tmp_path, monkeypatch):
    monkeypatch.setenv("XR1_CACHE_DIR", str(tmp_path / "cache"))


def _flipped(folder: Path) -> Path:
    """One ur5e episode with 50 bytes flipped inside a chunk: its summary reads, its messages fail their CRC."""
    path = write_square_episode(folder, 0, n=30)
    data = bytearray(path.read_bytes())
    for k in range(50):
        data[len(data) // 3 + k] ^= 0xFF
    path.write_bytes(bytes(data))
    return path


def _files(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def _learn(data: Path, out: Path):  # noqa: ANN202
    return run_cli("learn-codes", "--data", str(data), "--out", str(out), "--preset", "tiny", "--steps", "1",
                   "--no-progress")  # fmt: skip


def test_an_only_episode_with_corrupt_messages_is_named(tmp_path) -> None:
    path = _flipped(tmp_path / "data")
    before = _files(tmp_path / "data")
    r = _learn(tmp_path / "data", tmp_path / "run")
    assert r.code == 1 and "Traceback" not in r.err
    assert r.err.strip() == (
        f"error: {tmp_path / 'data'}: no valid episode of embodiment(s) ur5e to train on: 1 invalid episode file: "
        f"{path}: corrupt message data (CRCValidationError)"
    )
    assert _files(tmp_path / "data") == before  # no xr1_stats.json written into the input
    assert not (tmp_path / "run").exists()


def test_an_only_truncated_episode_is_named_in_one_line(tmp_path) -> None:
    path = write_square_episode(tmp_path / "data", 0, n=30)
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * 0.6)])
    r = _learn(tmp_path / "data", tmp_path / "run")
    assert r.code == 1
    lines = r.err.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0] and "truncated or unfinished MCAP" in lines[0], r.err


def test_many_invalid_files_name_three_and_point_to_validate(tmp_path) -> None:
    data = tmp_path / "data"
    for i in range(5):
        (data / f"bad{i}.mcap").parent.mkdir(parents=True, exist_ok=True)
        (data / f"bad{i}.mcap").write_bytes(b"not an mcap")
    r = _learn(data, tmp_path / "run")
    assert r.code == 1
    (line,) = r.err.strip().splitlines()
    assert "5 invalid episode files" in line and f"and 2 more (`xr1 data validate {data}`)" in line


def test_training_writes_nothing_into_its_data(tmp_path) -> None:
    data = tmp_path / "data"
    for s in range(2):
        write_square_episode(data, s, n=30)
    before = _files(data)
    assert _learn(data, tmp_path / "run").code == 0
    assert _files(data) == before
    assert (tmp_path / "run" / "stats.json").is_file()  # the statistics go with the checkpoint


def test_a_recovered_part_no_longer_fails_validation(tmp_path) -> None:
    import numpy as np

    meta = robot_meta()
    write_episode(tmp_path, meta, n=10, name="done")
    rng = np.random.default_rng(0)
    with pytest.raises(KeyboardInterrupt), EpisodeWriter(tmp_path, meta, name="p") as w:  # as kill -9 leaves it
        for i in range(30):
            w.add_step({c: rng.integers(0, 255, (16, 16, 3), dtype=np.uint8) for c in meta.cameras}, np.zeros(7) + i,
                       np.ones(7))  # fmt: skip
        raise KeyboardInterrupt
    r = run_cli("data", "validate", str(tmp_path), "--no-robot-check")
    assert r.code == 1 and "unfinished episode; salvage it with `xr1 data recover" in r.err
    r = run_cli("data", "recover", str(tmp_path / "p.mcap.part"))
    assert r.code == 0 and f"The original is kept as {tmp_path / 'p.mcap.part.salvaged'}" in r.out
    r = run_cli("data", "validate", str(tmp_path), "--no-robot-check")
    assert r.code == 0, r.err
    assert "2 valid, 0 invalid episode files" in r.out
