"""Inference engines for :meth:`XR1Policy.sample`: eager PyTorch (the reference) and ONNX Runtime.

``eager`` is the module itself. ``onnx`` (optional extra ``[onnx]``) runs the same weights as two graphs exported
from the module on first use, with ONNX Runtime's CPU execution provider and its graph optimisations (operator
fusion, constant folding, no per-operator Python dispatch):

- **prefix**, once per chunk: (images of the filled camera slots (1, k, 3, S, S), camera mask (1, k), state
  (1, D), language tokens (1, L, W) and their mask (1, L)) -> the backbone-token validity (1, Np) and the expert's
  per-layer prefix keys/values (1, Np, W) — the KV cache;
- **velocity**, once per Euler step: (x_t (1, T, D), t (1,), state (1, D), attention bias (1, n, Np + n): 0 or
  -inf, the keys/values) -> v (1, T, D).

The language encoder runs in PyTorch and its output is kept per instruction (it depends on the text alone; an
episode re-plans with one instruction). The Euler loop, the guide and the padded dims are
:meth:`XR1Policy.integrate`, shared with eager, so the engines differ only in the order of floating-point sums
(``tests/policy/test_engine.py``: the same chunk within 1e-4 normalised units on every shipped base).

A graph is exported per input signature (which camera slots are filled: the image encoder encodes present cameras
only); the instruction length and the prefix length are dynamic axes. Export takes ~2-3 s on the 2-core machine,
once per policy and signature, holding Python's lock: :meth:`xr1cli.policy.Policy.prepare` does it before a robot
runs. A session is made per graph and thread count.
"""

from __future__ import annotations

import contextlib
import io
import os
import warnings
from collections.abc import Callable, Iterator
from typing import Any

import torch
import torch.nn.functional as F
from torch import nn

from xr1cli.errors import NotAvailableError, unknown_choice
from xr1cli.models.flow import Guide
from xr1cli.models.policy.backbone import GridPool
from xr1cli.models.policy.model import Batch, XR1Policy

# ONNX Runtime's Linux wheels start a telemetry session when imported (a `.ses` file in the temporary folder, events
# queued for a server this robot may never reach): off unless the user asks for it.
os.environ.setdefault("ORT_DISABLE_TELEMETRY", "1")

ENGINES = ("eager", "onnx")
_PREFIX_INPUTS = ["images", "camera_mask", "state", "lang", "lang_mask"]
OPSET = 20  # the first with a Gelu operator (tanh approximation included): one kernel instead of eight, 12 % per step


def check_engine(name: str) -> str:
    """``name`` if it is an engine, else a UsageError listing the engines."""
    if name not in ENGINES:
        raise unknown_choice("inference engine", name, ENGINES)
    return name


class EagerEngine:
    """The module as it is: the reference every other engine is tested against."""

    name = "eager"

    def __init__(self, model: XR1Policy) -> None:
        self.model = model

    def sample(self, batch: Batch, noise: torch.Tensor, steps: int | None = None, guide: Guide | None = None):
        return self.model.sample(batch, noise, steps, guide)


class _GivenLanguage(nn.Module):
    """Stands in for the language encoder while the prefix graph is traced: it returns the graph's inputs."""

    def __init__(self) -> None:
        super().__init__()
        self.value: tuple[torch.Tensor, torch.Tensor] | None = None

    def forward(self, texts: object, device: torch.device) -> tuple[torch.Tensor, torch.Tensor]:
        assert self.value is not None
        return self.value


class _PrefixGraph(nn.Module):
    def __init__(self, model: XR1Policy, language: _GivenLanguage) -> None:
        super().__init__()
        self.model, self.language = model, language

    def forward(self, images, camera_mask, state, lang, lang_mask):  # noqa: ANN001, ANN201 (traced)
        self.language.value = (lang, lang_mask)
        batch = {"image_t": images, "camera_mask": camera_mask, "state": state, "instruction": None}
        out, kv = self.model.prefix(batch)
        return (out.valid, *[t for pair in kv for t in pair])


class _VelocityGraph(nn.Module):
    def __init__(self, model: XR1Policy) -> None:
        super().__init__()
        self.expert = model.expert

    def forward(self, x, t, state, mask, *kv):  # noqa: ANN001, ANN201 (traced)
        pairs = [(kv[2 * i], kv[2 * i + 1]) for i in range(len(kv) // 2)]
        return self.expert.velocity(x, t, state, pairs, mask, mask)


class _StaticGridPool(nn.Module):
    """:class:`GridPool` with its patch grid's side as a constant: the exporter's tracer turns shapes into
    tensors, which ``round`` does not take. The same arithmetic."""

    def __init__(self, pool: GridPool, patches: int) -> None:
        super().__init__()
        self.pool, self.g = pool, round(patches**0.5)

    def forward(self, feats: torch.Tensor) -> torch.Tensor:
        n, _, c = feats.shape
        grid = feats.transpose(1, 2).reshape(n, c, self.g, self.g)
        pooled = F.adaptive_avg_pool2d(grid, self.pool.side).flatten(2).transpose(1, 2)  # (N, tokens, C)
        return self.pool.ln(self.pool.proj(pooled)) + self.pool.pos


@contextlib.contextmanager
def _traceable(model: XR1Policy, language: nn.Module) -> Iterator[None]:
    """The backbone with the language encoder replaced by ``language`` and a grid pool by its static form."""
    backbone = model.backbone
    saved = backbone.language, backbone.resampler
    backbone.language = language
    if isinstance(backbone.resampler, GridPool):
        cfg = model.cfg.image
        backbone.resampler = _StaticGridPool(backbone.resampler, (cfg.image_size // cfg.patch) ** 2)
    try:
        yield
    finally:
        backbone.language, backbone.resampler = saved


def _export(module: nn.Module, args: tuple, names: list[str], outputs: list[str], dynamic: dict) -> bytes:
    buf = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # tracer warnings: the branches taken are part of the graph's signature
        torch.onnx.export(
            module, args, buf, input_names=names, output_names=outputs, dynamic_axes=dynamic, opset_version=OPSET,
            dynamo=False, do_constant_folding=True,
        )  # fmt: skip
    return buf.getvalue()


class OnnxEngine:
    """ONNX Runtime on the CPU: a prefix graph once per chunk and a velocity graph per Euler step."""

    name = "onnx"

    def __init__(self, model: XR1Policy, threads: int | None = None, spin: bool = False) -> None:
        """``threads``: ONNX Runtime's intra-op threads; None: torch's thread count when a session is made.
        ``spin``: idle worker threads spin instead of sleeping (faster on an idle machine, slower beside other
        busy processes: docs/policy.md, "Speed"; irrelevant on one thread)."""
        try:
            import onnxruntime as ort
        except ImportError:
            raise NotAvailableError("--engine onnx needs the optional extra: pip install 'xr1cli[onnx]'") from None
        self.model, self._ort = model, ort
        self.threads, self.spin = threads, spin
        self._graphs: dict[tuple, bytes] = {}  # ("prefix", camera-slot signature) | ("velocity",) -> ONNX graph
        self._sessions: dict[tuple, Any] = {}  # (graph key, threads) -> session
        self._language: dict[str, tuple[torch.Tensor, torch.Tensor]] = {}

    def _session(self, key: tuple, export: Callable[[], bytes]) -> Any:
        """The session of graph ``key`` at the current thread count (the graph is exported once: a thread count
        set after it, as deploy's ``reserve_core``, builds only a new session, which ONNX Runtime does without
        Python's lock)."""
        if key not in self._graphs:
            self._graphs[key] = export()
        threads = self.threads or torch.get_num_threads()
        if (key, threads) not in self._sessions:
            self._sessions[key, threads] = self._new_session(self._graphs[key], threads)
        return self._sessions[key, threads]

    def _new_session(self, graph: bytes, threads: int) -> Any:
        opts = self._ort.SessionOptions()
        opts.graph_optimization_level = self._ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        opts.intra_op_num_threads = threads
        opts.inter_op_num_threads = 1
        opts.execution_mode = self._ort.ExecutionMode.ORT_SEQUENTIAL
        # Beside another busy process a spinning worker thread steals the core the work needs (docs/policy.md).
        opts.add_session_config_entry("session.intra_op.allow_spinning", "1" if self.spin else "0")
        return self._ort.InferenceSession(graph, opts, providers=["CPUExecutionProvider"])

    def language(self, instruction: str) -> tuple[torch.Tensor, torch.Tensor]:
        """(tokens (1, L, W), mask (1, L)) of one instruction, computed once."""
        if instruction not in self._language:
            if len(self._language) > 256:
                self._language.clear()
            with torch.no_grad():
                tokens, mask = self.model.backbone.language([instruction], torch.device("cpu"))
            self._language[instruction] = (tokens.float().contiguous(), mask)
        return self._language[instruction]

    def _prefix_session(self, key: tuple, args: tuple) -> Any:
        def export() -> bytes:
            outputs = ["valid", *_kv_names(len(self.model.layer_map))]
            dynamic = {"lang": {1: "L"}, "lang_mask": {1: "L"}, **{o: {1: "Np"} for o in outputs}}
            stand_in = _GivenLanguage()
            with _traceable(self.model, stand_in), torch.no_grad():
                return _export(_PrefixGraph(self.model, stand_in), args, _PREFIX_INPUTS, outputs, dynamic)

        return self._session(("prefix", key), export)

    def _velocity_session(self, args: tuple) -> Any:
        def export() -> bytes:
            kv = _kv_names(len(self.model.layer_map))
            dynamic = {"mask": {2: "Nk"}, **{n: {1: "Np"} for n in kv}}
            with torch.no_grad():
                return _export(_VelocityGraph(self.model), args, ["x", "t", "state", "mask", *kv], ["v"], dynamic)

        return self._session(("velocity",), export)

    def sample(
        self, batch: Batch, noise: torch.Tensor, steps: int | None = None, guide: Guide | None = None
    ) -> torch.Tensor:
        """:meth:`XR1Policy.sample` for one sample (B = 1) given as images (``image_t``), not patch embeddings."""
        if noise.shape[0] != 1 or "image_features" in batch or noise.device.type != "cpu":
            return self.model.sample(batch, noise, steps, guide)  # the graphs are built for predict_chunk's input
        camera_mask: torch.Tensor = batch["camera_mask"]  # type: ignore[assignment]
        filled = camera_mask[0]
        images: torch.Tensor = batch["image_t"]  # type: ignore[assignment]
        state: torch.Tensor = batch["state"]  # type: ignore[assignment]
        if not bool(filled.all()):  # the backbone leaves unfilled slots out; the graph sees the filled ones only
            images, camera_mask = images[:, filled], camera_mask[:, filled]
        key = (tuple(filled.tolist()), tuple(images.shape))
        lang, lang_mask = self.language(batch["instruction"][0])  # type: ignore[index]
        args = (images.float().contiguous(), camera_mask, state.float().contiguous(), lang, lang_mask)
        session = self._prefix_session(key, args)
        outs = session.run(None, {n: a.numpy() for n, a in zip(_PREFIX_INPUTS, args, strict=True)})
        valid = torch.from_numpy(outs[0])
        # The attention mask as an additive bias (0 where seen, -inf where not): the softmax of a boolean mask, without
        # converting it in every layer of every step (12 % of a step)
        allowed = self.model.expert.attention_mask(valid)
        mask = torch.zeros(allowed.shape).masked_fill_(~allowed, float("-inf"))
        kv = outs[1:]  # the KV cache: computed once, an input of every Euler step
        feeds = {"state": args[2].numpy(), "mask": mask.numpy(), **dict(zip(_kv_names(len(kv) // 2), kv, strict=True))}
        velocity = None

        def run(x: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
            nonlocal velocity
            if velocity is None:
                velocity = self._velocity_session((x, t, state, mask, *[torch.from_numpy(a) for a in kv]))
            xs = x.float().contiguous().numpy()
            return torch.from_numpy(velocity.run(None, {**feeds, "x": xs, "t": t.float().numpy()})[0])

        return self.model.integrate(run, batch, noise, steps, guide)


def _kv_names(depth: int) -> list[str]:
    return [f"{kind}{i}" for i in range(depth) for kind in ("k", "v")]


def make_engine(name: str, model: XR1Policy) -> EagerEngine | OnnxEngine:
    """The engine ``name`` (:data:`ENGINES`) over ``model``."""
    check_engine(name)
    return OnnxEngine(model) if name == "onnx" else EagerEngine(model)
