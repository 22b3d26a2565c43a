"""LeRobot datasets in and out: ``xr1 data import --format lerobot`` and ``xr1 data export --format lerobot``.

- :mod:`.layout`: the dataset folder (``meta/info.json``, tasks, episodes; format v3.0 and v2.1), read-only.
- :mod:`.mp4`: camera streams as MP4 (AV1 or H.264) through PyAV, no system FFmpeg.
- :mod:`.importer`: a LeRobot dataset -> xr1 episodes.
- :mod:`.exporter`: xr1 episodes -> a LeRobot v3.0 dataset.

pyarrow and PyAV come with the ``lerobot`` extra (``pip install 'xr1cli[lerobot]'``); :func:`require` says so
in one line where they are missing. The ``lerobot`` package itself is never imported.
"""

from __future__ import annotations

from xr1cli.errors import XR1Error

EXTRA_HINT = "pip install 'xr1cli[lerobot]'"


def require() -> None:
    """Fail in one line, naming the extra, where pyarrow or PyAV is not installed."""
    missing = []
    for module in ("pyarrow", "av"):
        try:
            __import__(module)
        except ImportError:
            missing.append(module)
    if missing:
        raise XR1Error(f"LeRobot import/export needs {' and '.join(missing)}: {EXTRA_HINT}")
