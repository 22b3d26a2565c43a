"""The CAN transport layer, under every driver and emulator: python-can buses with bounded sends and a reader
thread (``transport``), SLCAN on the host and an emulated SLCAN adapter (``slcan``), an emulator's end of a bus
and its serving thread (``ports``), and the loopback line server both side channels use (``loopback``).
Nothing here knows a motor protocol."""
