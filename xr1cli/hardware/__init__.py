"""CAN hardware: arm drivers (Damiao motors, AgileX Piper arms), a python-can transport, the CAN robot backend and
emulators.

Modules: ``driver`` (the arm-driver seam), ``damiao``/``damiao_driver``/``motorbus`` (Damiao frames, driver,
cycles), ``piper``/``piper_feedback``/``piper_driver`` (Piper frames and driver), ``transport`` (python-can),
``config`` (hardware.toml), ``backend`` (CanRobot; its servo thread in ``servo``, bring-up in ``bringup``, the host
watchdog in ``watchdog``), ``feedforward`` (gravity torques), ``plant``/``motor_model``/``emulator``/``slcan``/
``piper_arm_emulator``/``piper_station`` (simulated hardware), ``scene_control``/``emulated_scene`` (the
emulator's task scene and its side channel), ``cameras``, ``estop``. Drivers and emulation only: nothing here
imports ``xr1cli.deploy``.
Importing this package imports none of them.
"""
