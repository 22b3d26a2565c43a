"""The CAN robot, the same for every motor family: ``backend`` (:class:`CanRobot`, the robot interface over
arm drivers), ``driver`` (the arm-driver seam every family implements), ``drivers`` (a robot's drivers from its
hardware.toml, through the family registry), ``servo`` (the servo thread, safe states, trips and re-arm),
``bringup`` (bring-up, cameras, kinematics), ``watchdog`` (the host watchdog for hardware without a command
timeout of its own), ``estop`` (the e-stop key), ``cameras`` (OpenCV and emulator cameras)."""
