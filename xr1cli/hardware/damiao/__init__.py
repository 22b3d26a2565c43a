"""The ``damiao`` motor family: Damiao DM-J motors in MIT mode on one shared bus.

``protocol`` (pure frame packing and decoding, no I/O), ``motorbus`` (parameter access, enable/disable, the
command cycle, reply matching and freshness), ``driver`` (the arm driver: bring-up, faults, the silence rule),
``feedforward`` (the gravity torque every MIT command carries, and its torque check), ``bench`` (`xr1 hw scan`,
`check`, `zero`), ``family`` (its entry in :data:`xr1cli.hardware.families.FAMILIES`). Its emulated motors are in
:mod:`xr1cli.hardware.emulation`."""
