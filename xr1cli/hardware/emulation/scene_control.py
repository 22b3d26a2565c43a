"""Emulator-only side channel: reset an emulated task scene to a seed, score it and render it.

:class:`SceneOracle` answers the operations below for a task scene behind an emulator. In-process deploy calls it
directly; ``xr1 hw emulate --task T --control-port P`` serves it (:class:`SceneServer`) next to the emulated SLCAN
adapter, so that ``xr1 deploy --backend can --interface slcan ... --emulator-control 127.0.0.1:P`` evaluates a
policy on motors in another process exactly as on the in-process emulator (:class:`SceneClient`; both ends have
the same ``call(op, **fields)``, and :class:`~xr1cli.hardware.emulation.emulated_scene.EmulatedScene` works on either). **A real robot has no such oracle**: nothing on a CAN bus
can put the world back to a seed or tell whether a task succeeded (deploy on hardware asks a person, or reports
success as not measured).

Protocol: one JSON object per line over TCP, loopback only, one client at a time. Requests ``{"op": OP, ...}``;
answers ``{"ok": true, ...}`` or ``{"ok": false, "error": "one line"}``:

| op | request | answer |
| --- | --- | --- |
| ``info`` | | ``robot``, ``task``, ``instruction``, ``max_steps`` |
| ``reset`` | ``seed`` (int or null) | ``joints`` (action layout, joint side), ``instruction``, ``max_steps`` |
| ``success`` | | ``success`` (the task predicate now; latching tasks stay solved until the next reset) |
| ``keypoints`` | | ``keypoints``: name -> [x, y, z, qw, qx, qy, qz] |
| ``images`` | ``cameras``, ``size`` [H, W] | ``images``: name -> base64 of H*W*3 uint8 RGB |

On ``reset`` the emulator also latches every driving motor's setpoint on its new position (the scene teleported,
the motors' last commands would drag it back); the host pauses its MIT commands around the call
(``CanRobot.reposition``).
"""

from __future__ import annotations

import base64
import contextlib
import json
import socket
import threading
from typing import Any

import numpy as np

from xr1cli.errors import HardwareError, UsageError
from xr1cli.hardware.bus.loopback import LOOPBACK, LoopbackLineServer


def parse_address(address: str) -> tuple[str, int]:
    """``HOST:PORT`` (or ``PORT``) on loopback -> (host, port). Anything else: UsageError."""
    host, _, port = address.rpartition(":")
    host = host or "127.0.0.1"
    if host not in LOOPBACK or not port.isdigit():
        raise UsageError(
            f"emulator control address '{address}' must be 127.0.0.1:PORT (the emulator's side channel is loopback only)"
        )
    return host, int(port)


class SceneOracle:
    """Answers the side channel's operations for a task scene (a connected SimRobot) behind an
    :class:`~xr1cli.hardware.emulation.damiao_emulator.Emulator`: JSON-ready dicts, in-process or for :class:`SceneServer`."""

    def __init__(self, sim: Any, emulator: Any) -> None:
        self.sim, self.emulator = sim, emulator
        self._renderers: dict[tuple[int, int], Any] = {}

    def call(self, op: str, **fields: Any) -> dict[str, Any]:
        sim, plant = self.sim, self.emulator.plant
        if op == "info":
            return {
                "robot": sim.description.name,
                "task": sim.task.name,
                "instruction": sim.instruction,
                "max_steps": int(sim.max_steps),
            }
        if op == "reset":
            with plant.lock:
                sim.reset(fields.get("seed"))
                self.emulator.latch_positions()
                joints = self.emulator.joint_positions()
            return {"joints": joints, "instruction": sim.instruction, "max_steps": int(sim.max_steps)}
        if op == "success":
            with plant.lock:
                return {"success": bool(sim.success())}
        if op == "keypoints":
            with plant.lock:
                return {"keypoints": {k: np.asarray(v).tolist() for k, v in sim.keypoints().items()}}
        if op == "images":
            return {"images": self._images(list(fields["cameras"]), tuple(fields["size"]))}
        raise ValueError(f"unknown op {op!r}; valid: info, reset, success, keypoints, images")

    def close(self) -> None:
        for r in self._renderers.values():
            r.close()
        self._renderers = {}

    def _images(self, cameras: list[str], size: tuple[int, int]) -> dict[str, str]:
        import mujoco

        from xr1cli.hardware.robot.cameras import SCENE_OPTION

        plant = self.emulator.plant
        if size not in self._renderers:  # created on this thread: the GL context lives here
            plant.model.vis.quality.shadowsize = 0
            plant.model.vis.quality.offsamples = 0
            self._renderers[size] = mujoco.Renderer(plant.model, *size)
        renderer = self._renderers[size]
        out = {}
        for name in cameras:
            with plant.lock:
                renderer.update_scene(plant.data, camera=name, scene_option=SCENE_OPTION)
            out[name] = base64.b64encode(renderer.render().tobytes()).decode()
        return out


class SceneServer(LoopbackLineServer):
    """Serves a :class:`SceneOracle` (a task scene behind an emulator) on loopback, one JSON line per call."""

    RECV_SIZE = 65536

    def __init__(self, sim: Any, emulator: Any, port: int = 0, host: str = "127.0.0.1") -> None:
        if host not in LOOPBACK:
            raise UsageError("the emulator control channel listens on loopback only")
        self.oracle = SceneOracle(sim, emulator)
        super().__init__(host, port, "scene-control")

    @property
    def address(self) -> str:
        return f"{self.host}:{self.port}"

    def _stopped(self) -> None:
        self.oracle.close()  # on the server's thread: the renderers' GL context lives there

    def _line(self, client: socket.socket, line: bytes) -> None:
        try:
            request = json.loads(line)
            answer = {"ok": True, **self.oracle.call(request.pop("op", None), **request)}
        except Exception as e:  # noqa: BLE001 - every failure goes back to the host as one line
            answer = {"ok": False, "error": f"{type(e).__name__}: {e}"}
        client.sendall(json.dumps(answer).encode() + b"\n")


class SceneClient:
    """The host's end of the side channel. Every call raises HardwareError with the emulator's one-line reason."""

    # Generous: the channel carries the emulator's rendered camera images and resets, not motor traffic (whose
    # timeouts are the safety ones); an emulator sharing a loaded 2-core host took over 2 s to render at times.
    def __init__(self, address: str, timeout: float = 10.0) -> None:
        self.address = address
        host, port = parse_address(address)
        try:
            self._sock = socket.create_connection((host, port), timeout=timeout)
        except OSError as e:
            raise HardwareError(f"no emulator control channel at {address} ({e.strerror or e})") from e
        self._sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._file = self._sock.makefile("rb")
        self._lock = threading.Lock()

    def call(self, op: str, **fields: Any) -> dict[str, Any]:
        with self._lock:
            try:
                self._sock.sendall(json.dumps({"op": op, **fields}).encode() + b"\n")
                line = self._file.readline()
            except OSError as e:
                raise HardwareError(f"emulator control channel {self.address}: {op} failed ({e})") from e
        if not line:
            raise HardwareError(f"emulator control channel {self.address} closed")
        answer = json.loads(line)
        if not answer.pop("ok", False):
            raise HardwareError(f"emulator control {op}: {answer.get('error', 'failed')}")
        return answer

    def images(self, cameras: list[str], size: tuple[int, int]) -> dict[str, np.ndarray]:
        h, w = size
        raw = self.call("images", cameras=cameras, size=[h, w])["images"]
        return {k: np.frombuffer(base64.b64decode(v), dtype=np.uint8).reshape(h, w, 3).copy() for k, v in raw.items()}

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self._file.close()
            self._sock.close()


class RemoteCamera:
    """A camera of the emulated scene in another process, rendered there (read through the side channel)."""

    def __init__(self, client: SceneClient, name: str, size: tuple[int, int]) -> None:
        self.client, self.name, self.size = client, name, size

    def read(self) -> np.ndarray:
        return self.client.images([self.name], self.size)[self.name]

    def close(self) -> None:
        pass
