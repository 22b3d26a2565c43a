"""`robot_path`: points ``$XR1_ROBOT_PATH`` at a folder of the test's choosing, the loader's cache cleared."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from xr1cli.robots import description as desc_mod


@pytest.fixture
def robot_path(monkeypatch: pytest.MonkeyPatch) -> Iterator[Callable[[Path], None]]:
    def use(folder: Path) -> None:
        monkeypatch.setenv("XR1_ROBOT_PATH", str(folder))
        desc_mod._load_folder.cache_clear()

    yield use
    desc_mod._load_folder.cache_clear()
