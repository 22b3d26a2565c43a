"""The `robot` fixture (every robot on the robot path, its description and compiled MJCF) and `robot_path` (an empty
robot folder of the test's own, first on the search path)."""

from __future__ import annotations

import mujoco
import pytest

from tests.robots.helpers import RobotAndModel
from xr1cli.robots import description as desc_mod
from xr1cli.robots.description import load_robot, robot_names


@pytest.fixture(scope="module", params=robot_names())
def robot(request: pytest.FixtureRequest) -> RobotAndModel:
    d = load_robot(request.param)
    return d, mujoco.MjModel.from_xml_path(str(d.mjcf))


@pytest.fixture
def robot_path(tmp_path, monkeypatch):  # noqa: ANN001, ANN201
    """An empty folder first on ``$XR1_ROBOT_PATH`` (statistics cached beside it), the loader's cache cleared."""
    root = tmp_path / "robots"
    root.mkdir()
    monkeypatch.setenv("XR1_ROBOT_PATH", str(root))
    monkeypatch.setenv("XR1_CACHE_DIR", str(tmp_path / "cache"))
    desc_mod._load_folder.cache_clear()
    yield root
    desc_mod._load_folder.cache_clear()
