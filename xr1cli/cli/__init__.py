"""Thin typer commands: parse, build a config, call the library. No logic lives here.

Imported before any command loads torch, so the OpenMP runtime (which reads its environment once, when torch
loads it) sees :data:`OMP_SPIN`: a thread that waits for the others spins this many times before it sleeps. The
default (300,000) held a core another process needed, and two threads ran 2-3x slower than one beside a busy
process; 1,000 is as fast as the default on an idle machine (docs/policy.md, "Training speed"). A value the user
set wins.
"""

import os

OMP_SPIN = "1000"
os.environ.setdefault("GOMP_SPINCOUNT", OMP_SPIN)
