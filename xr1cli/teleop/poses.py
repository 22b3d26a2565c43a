"""Now :mod:`xr1cli.experts.poses` (below deploy and teleop); this name is that module itself, not a copy."""

import sys

from xr1cli.experts import poses as _moved

sys.modules[__name__] = _moved
