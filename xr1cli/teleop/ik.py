"""Now :mod:`xr1cli.experts.ik` (below deploy and teleop); this name is that module itself, not a copy."""

import sys

from xr1cli.experts import ik as _moved

sys.modules[__name__] = _moved
