"""CAN hardware: the Damiao motor protocol, a python-can transport, the CAN robot backend and an emulator.

Modules: ``damiao`` (frames), ``transport`` (python-can), ``config`` (hardware.toml), ``motorbus`` (cycles),
``backend`` (CanRobot; its servo thread in ``servo``, bring-up in ``bringup``), ``feedforward`` (gravity torques),
``plant``/``motor_model``/``emulator``/``slcan`` (simulated hardware), ``scene_control``/``emulated_scene`` (the
emulator's task scene and its side channel), ``cameras``, ``estop``. Drivers and emulation only: nothing here
imports ``xr1cli.deploy``.
Importing this package imports none of them.
"""
