import os
from pathlib import Path

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

# Tests that keep wall-clock deadlines (a control loop's period, motor watchdogs, a Ctrl-C mid-recording): `make
# test` runs them in one process after the rest, which runs on two workers; beside another busy worker they missed
# their timing. Everything under these paths is marked `realtime`.
REALTIME = ("teleop", "hardware", "train/test_interrupt.py", "deploy/test_can_deploy.py")
_HERE = Path(__file__).parent


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    roots = [_HERE / p for p in REALTIME]
    for item in items:
        path = Path(item.fspath)
        if any(path == r or r in path.parents for r in roots):
            item.add_marker(pytest.mark.realtime)
