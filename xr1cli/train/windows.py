"""A run's window config as its config.json stores it: :func:`~xr1cli.data.run_window.read_window`, re-exported
here where the training stack has always imported it."""

from xr1cli.data.run_window import read_window

__all__ = ["read_window"]
