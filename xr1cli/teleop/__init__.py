"""Making demonstrations: keyboard and leader-arm teleoperation and the recording session (the scripted experts
and the IK they and the keyboard use are :mod:`xr1cli.experts`)."""
