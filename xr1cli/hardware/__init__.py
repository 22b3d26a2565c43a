"""CAN hardware: the Damiao motor protocol, a python-can transport, the CAN robot backend and an emulator.

Modules: ``damiao`` (frames), ``transport`` (python-can), ``config`` (hardware.toml), ``motorbus`` (cycles),
``backend`` (CanRobot; its servo thread in ``servo``, bring-up in ``bringup``, the emulated task scene in
``emulated_scene``), ``feedforward`` (gravity torques), ``plant``/``motor_model``/``emulator``/``slcan`` (simulated
hardware), ``cameras``, ``estop``.
Importing this package imports none of them.
"""
