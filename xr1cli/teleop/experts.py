"""The scripted experts, now :mod:`xr1cli.experts` (below deploy and teleop, which both use them).

``xr1cli.teleop.experts`` and its submodules (``xr1cli.teleop.experts.base``, ``.policy``, ``.pick_place``, ...)
stay importable for existing scripts: each name is the moved module itself, not a copy, so classes, the registry
and anything patched on them are shared.
"""

import importlib
import pkgutil
import sys

import xr1cli.experts as _experts

for _info in pkgutil.iter_modules(_experts.__path__):
    if _info.name not in ("ik", "poses"):  # those were xr1cli.teleop.ik / xr1cli.teleop.poses
        sys.modules[f"{__name__}.{_info.name}"] = importlib.import_module(f"xr1cli.experts.{_info.name}")
sys.modules[__name__] = _experts
