"""Reading checkpoint folders: every failure is one CheckpointError line."""

import json

import pytest

from xr1cli.checkpoints import FORMAT, open_checkpoint
from xr1cli.errors import CheckpointError


def test_open_checkpoint_errors_are_one_line(tmp_path):
    with pytest.raises(CheckpointError, match="not found"):
        open_checkpoint(tmp_path / "nope")
    with pytest.raises(CheckpointError, match="no config.json"):
        open_checkpoint(tmp_path)
    (tmp_path / "config.json").write_text(json.dumps({"format": FORMAT, "stage": "stage2"}))
    with pytest.raises(CheckpointError, match="is a stage2 checkpoint, not a stage1 one"):
        open_checkpoint(tmp_path, "stage1")
    (tmp_path / "config.json").write_text("{")
    with pytest.raises(CheckpointError, match="not valid JSON"):
        open_checkpoint(tmp_path)
