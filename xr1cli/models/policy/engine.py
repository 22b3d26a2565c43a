"""Inference engines for :meth:`XR1Policy.sample`: eager PyTorch (the reference) and ONNX Runtime.

``eager`` is the module itself. ``onnx`` (optional extra ``[onnx]``) runs the same weights as one graph per
chunk, exported from the module on first use, with ONNX Runtime's CPU execution provider and its graph
optimisations (operator fusion, constant folding, no per-operator Python dispatch): (images of the filled camera
slots (1, k, 3, S, S), camera mask (1, k), state (1, D), language tokens (1, L, W) and their mask (1, L), dim mask
(1, D), noise (1, T, D), guide actions (1, T, D) and weights (1, T, 1)) -> actions (1, T, D).

The graph is :meth:`XR1Policy.prefix` followed by :meth:`XR1Policy.integrate` with the expert's velocity on the
cached prefix (the KV cache), traced: the Euler loop, the guide and the padded dims are the code eager runs,
unrolled, so the engines differ only in the order of floating-point sums (``tests/policy/test_engine.py``: the
same chunk within 1e-4 normalised units on every shipped base). One call per chunk instead of one per Euler step:
no Python between the steps, so it is as fast without spinning worker threads and faster with them
(docs/policy.md, "Speed"). A chunk without a guide runs the same graph with guide weights 0 (a lerp by 0 leaves
every action as it is).

The language encoder runs in PyTorch and its output is kept per instruction (it depends on the text alone; an
episode re-plans with one instruction). A graph is exported per signature (which camera slots are filled: the
image encoder encodes present cameras only; the image size; the number of Euler steps); the instruction length is
a dynamic axis. Export takes ~3 s on the 2-core machine, once per policy and signature, holding Python's lock:
:meth:`xr1cli.policy.Policy.prepare` does it before a robot runs. A session is made per graph and thread count.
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
_INPUTS = ["images", "camera_mask", "state", "lang", "lang_mask", "dim_mask", "noise", "guide_actions", "guide_weights"]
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
    """Stands in for the language encoder while the chunk graph is traced: it returns the graph's inputs."""

    def __init__(self) -> None:
        super().__init__()
        self.value: tuple[torch.Tensor, torch.Tensor] | None = None

    def forward(self, texts: object, device: torch.device) -> tuple[torch.Tensor, torch.Tensor]:
        assert self.value is not None
        return self.value


class _ChunkGraph(nn.Module):
    """The prefix, then ``steps`` Euler steps of the expert on its KV cache: one chunk (:meth:`XR1Policy.sample`)."""

    def __init__(self, model: XR1Policy, language: _GivenLanguage, steps: int) -> None:
        super().__init__()
        self.model, self.language, self.steps = model, language, steps

    def forward(self, images, camera_mask, state, lang, lang_mask, dim_mask, noise, guide_a, guide_w):  # noqa: ANN001, ANN201 (traced)
        self.language.value = (lang, lang_mask)
        batch = {
            "image_t": images,
            "camera_mask": camera_mask,
            "state": state,
            "dim_mask": dim_mask,
            "instruction": None,
        }
        out, kv = self.model.prefix(batch)
        # The attention mask as an additive bias (0 where seen, -inf where not), made once for every layer and step:
        # the softmax of a boolean mask without converting it in each (12 % of a step)
        expert = self.model.expert
        allowed = expert.attention_mask(out.valid)
        bias = torch.zeros(allowed.shape).masked_fill(~allowed, float("-inf"))

        def velocity(x: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
            return expert.velocity(x, t, state, kv, bias, bias)

        return self.model.integrate(velocity, batch, noise, self.steps, (guide_a, guide_w))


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
    """ONNX Runtime on the CPU: one graph call per chunk (the prefix and every Euler step)."""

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
        self._graphs: dict[tuple, bytes] = {}  # (camera slots filled, image shape, Euler steps) -> ONNX graph
        # (graph key, threads) -> (session, the names of its inputs: the exporter drops inputs a graph ignores, as
        # the regression head's noise)
        self._sessions: dict[tuple, tuple[Any, frozenset[str]]] = {}
        self._language: dict[str, tuple[torch.Tensor, torch.Tensor]] = {}

    def _session(self, key: tuple, export: Callable[[], bytes]) -> tuple[Any, frozenset[str]]:
        """The session of graph ``key`` at the current thread count (the graph is exported once: a thread count
        set after it, as deploy's ``reserve_core``, builds only a new session, which ONNX Runtime does without
        Python's lock)."""
        if key not in self._graphs:
            self._graphs[key] = export()
        threads = self.threads or torch.get_num_threads()
        if (key, threads) not in self._sessions:
            session = self._new_session(self._graphs[key], threads)
            self._sessions[key, threads] = session, frozenset(i.name for i in session.get_inputs())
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

    def _chunk_session(self, key: tuple, args: tuple) -> tuple[Any, frozenset[str]]:
        """``key``: (camera slots filled, image shape, Euler steps)."""
        steps = key[2]

        def export() -> bytes:
            dynamic = {"lang": {1: "L"}, "lang_mask": {1: "L"}}
            stand_in = _GivenLanguage()
            with _traceable(self.model, stand_in), torch.no_grad():
                return _export(_ChunkGraph(self.model, stand_in, steps), args, _INPUTS, ["actions"], dynamic)

        return self._session(key, export)

    def sample(
        self, batch: Batch, noise: torch.Tensor, steps: int | None = None, guide: Guide | None = None
    ) -> torch.Tensor:
        """:meth:`XR1Policy.sample` for one sample (B = 1) given as images (``image_t``), not patch embeddings."""
        if noise.shape[0] != 1 or "image_features" in batch or noise.device.type != "cpu":
            return self.model.sample(batch, noise, steps, guide)  # the graphs are built for predict_chunk's input
        steps = steps or self.model.cfg.expert.flow_steps
        camera_mask: torch.Tensor = batch["camera_mask"]  # type: ignore[assignment]
        filled = camera_mask[0]
        images: torch.Tensor = batch["image_t"]  # type: ignore[assignment]
        state: torch.Tensor = batch["state"]  # type: ignore[assignment]
        if not bool(filled.all()):  # the backbone leaves unfilled slots out; the graph sees the filled ones only
            images, camera_mask = images[:, filled], camera_mask[:, filled]
        dim_mask = batch.get("dim_mask")
        if dim_mask is None:  # no padded dims: every dim is kept, as integrate keeps them without a mask
            dim_mask = torch.ones(state.shape, dtype=torch.bool)
        if guide is None:  # weights 0: the graph's guide moves no action
            guide = (torch.zeros_like(noise), torch.zeros(*noise.shape[:2], 1))
        lang, lang_mask = self.language(batch["instruction"][0])  # type: ignore[index]
        args = (
            images.float().contiguous(), camera_mask, state.float().contiguous(), lang, lang_mask, dim_mask,
            noise.float().contiguous(), guide[0].float().contiguous(), guide[1].float().contiguous(),
        )  # fmt: skip
        session, used = self._chunk_session((tuple(filled.tolist()), tuple(images.shape), steps), args)
        out = session.run(None, {n: a.numpy() for n, a in zip(_INPUTS, args, strict=True) if n in used})[0]
        return torch.from_numpy(out)


def make_engine(name: str, model: XR1Policy) -> EagerEngine | OnnxEngine:
    """The engine ``name`` (:data:`ENGINES`) over ``model``."""
    check_engine(name)
    return OnnxEngine(model) if name == "onnx" else EagerEngine(model)
