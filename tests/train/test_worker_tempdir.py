"""DataLoader workers under a long TMPDIR: their sockets must still fit in an AF_UNIX path, or training hangs."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
LOAD = """
import torch
from torch.utils.data import DataLoader, TensorDataset
from xr1cli.train.worker_tempdir import use_short_worker_tempdir
folder = use_short_worker_tempdir()
batches = list(DataLoader(TensorDataset(torch.arange(8.0)), batch_size=4, num_workers=1))
print(len(batches), len(folder))
"""


def test_workers_run_under_a_tmpdir_too_long_for_their_sockets(tmp_path):
    long = tmp_path / ("d" * (120 - len(str(tmp_path))))
    long.mkdir()
    env = {**os.environ, "TMPDIR": str(long), "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    r = subprocess.run([sys.executable, "-c", LOAD], env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    n, length = map(int, r.stdout.split())
    assert n == 2 and length + len("/listener-xxxxxxxx") <= 107
