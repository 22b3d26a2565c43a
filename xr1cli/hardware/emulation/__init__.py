"""Emulated hardware, apart from the drivers it answers: a MuJoCo simulation behind emulated motors.

``robots`` (a robot's emulator, picked by motor family), ``plant`` (the physics), ``clock`` (an emulator's
schedule and how far it fell behind), ``damiao_emulator`` / ``damiao_motor`` (Damiao motors), ``piper_station``
/ ``piper_controller`` (Piper arm controllers behind one plant), ``piper_sdk_controller`` (a second, stricter
reading of the Piper SDK), ``piper_leader`` (an emulated leader arm), ``scene_control`` (an emulated task scene's
oracle and its loopback side channel) and ``emulated_scene`` (that scene as an episode's Scene). Emulator only:
a real robot has no oracle."""
