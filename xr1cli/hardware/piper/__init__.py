"""The ``piper`` motor family: an AgileX Piper arm's own controller, one bus per arm.

``fields`` (field codes, limits, the codec's errors), ``protocol`` (command frames, host -> arm), ``feedback``
(feedback frames, arm -> host), ``feedback_state`` (what the host last heard, checked for plausibility),
``driver`` (the arm driver: bring-up, faults, the safe state and the stop/resume order), ``arm_config`` (its
``[[arms]]`` table), ``leader`` (listening to a leader arm), ``bench`` (`xr1 hw check`), ``family`` (its entry in
:data:`xr1cli.hardware.families.FAMILIES`). Its emulated controllers are in :mod:`xr1cli.hardware.emulation`."""
