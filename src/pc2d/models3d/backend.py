"""The sparse-convolution backend behind one interface: spconv 2.x, the only one wired (``model.backend``).

The network (``minkunet.py``) only calls the functions of a ``Backend``: build a sparse tensor, read/replace its
features, and make the three convolution kinds (submanifold, strided down, inverse up). Another library would
be one more ``Backend`` and one config value (``model.backend``), like mmdet3d's ``sparseconv_backend``.

spconv's CPU wheel has defects, worked around by ``apply_cpu_fixes``:

1. backward calls ``torch.cuda.current_stream()`` unconditionally (``cppcore.get_current_stream``), which
   raises "Torch not compiled with CUDA enabled" on a CPU-only torch (upstream issue spconv#366) -> return
   stream 0 when CUDA is absent;
2. its native gather-GEMM-scatter loop (``ops.indice_conv`` / ``indice_conv_backward`` on CPU tensors) calls a
   compiled CPU gather / scatter-add (``SpconvOps.gather_cpu`` / ``scatter_add_cpu``) that intermittently
   returns wrong numbers with 2 threads, and wraps every one of its 27 per-offset calls in tensor-view
   conversions that cost about a fifth of a training step -> the same loop in torch ops (``index_select``, ``mm``,
   ``index_add_``: ``cpu_indice_conv`` / ``cpu_indice_conv_backward``), in spconv's order, so the numbers are
   bit-identical to spconv's loop with a correct gather;
3. (speed) that loop issues many small ``mm`` calls: on 2 threads they spin in OpenMP barriers and, when other
   processes share the cores, a small U-Net step went from 0.4 s to 8 s; torch's 2-thread ``index_add_`` is
   ~1000x slower there (0.4 ms on one thread against 365 ms on two under load) -> the loop runs on one thread;
   the rest of the network (BatchNorm, ReLU, the loss) keeps torch's thread count.

All of this only touches CPU tensors: the CUDA path and the stream patch defer to spconv whenever CUDA is in use.
``tests/test_models3d_backend.py`` checks the result against dense ``conv3d`` / ``conv_transpose3d``, forward and
backward, many times.
"""

from __future__ import annotations

import functools
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, Callable

import torch
from torch import nn

from pc2d.errors import ConfigError, MissingDependencyError
from pc2d.runtime import torch_threads

BACKENDS = ("spconv",)


def _per_offset(filters: torch.Tensor) -> torch.Tensor:
    """spconv's KRSC filters (out, *kernel, in) as (out, offsets, in)."""
    return filters.reshape(filters.shape[0], -1, filters.shape[-1])


def _offsets(indice_pair_num: torch.Tensor, subm: bool) -> Iterator[tuple[int, int]]:
    """(kernel offset, pair count) of each offset the loop visits, as spconv's does: a submanifold conv's centre
    is the identity (one dense mm) and its offsets past the centre mirror the counts before it."""
    nums = indice_pair_num.tolist()
    centre = len(nums) // 2
    for i, n in enumerate(nums):
        if subm and i == centre:
            continue
        n = nums[len(nums) - i - 1] if subm and i > centre else n
        if n > 0:
            yield i, n


def _pairs(indice_pairs: torch.Tensor, inverse: bool) -> tuple[torch.Tensor, torch.Tensor]:
    """(input rows, output rows) per offset, as int64 for torch's index ops (one conversion per conv)."""
    pairs = indice_pairs.long()
    return pairs[int(inverse)], pairs[int(not inverse)]


def cpu_indice_conv(features: torch.Tensor, filters: torch.Tensor, indice_pairs: torch.Tensor,
                    indice_pair_num: torch.Tensor, num_activate_out: int, inverse: bool = False,
                    subm: bool = False) -> torch.Tensor:
    """One sparse conv: out[o] += features[i] @ W_k.T for each pair (i, o) of each kernel offset k."""
    w = _per_offset(filters)
    features = features.contiguous()
    out = (torch.mm(features, w[:, w.shape[1] // 2].T) if subm
           else features.new_zeros((num_activate_out, w.shape[0])))
    p_in, p_out = _pairs(indice_pairs, inverse)
    for k, n in _offsets(indice_pair_num, subm):
        out.index_add_(0, p_out[k, :n], torch.mm(features.index_select(0, p_in[k, :n]), w[:, k].T))
    return out


def cpu_indice_conv_backward(features: torch.Tensor, filters: torch.Tensor, out_bp: torch.Tensor,
                             indice_pairs: torch.Tensor, indice_pair_num: torch.Tensor, inverse: bool = False,
                             subm: bool = False) -> tuple[torch.Tensor, torch.Tensor]:
    """Gradients of ``cpu_indice_conv`` for its features and filters, given the output's gradient ``out_bp``."""
    w = _per_offset(filters)
    features, out_bp = features.contiguous(), out_bp.contiguous()
    dw = torch.zeros_like(w)
    if subm:
        centre = w.shape[1] // 2
        dw[:, centre] = torch.mm(out_bp.T, features)
        din = torch.mm(out_bp, w[:, centre])
    else:
        din = torch.zeros_like(features)
    p_in, p_out = _pairs(indice_pairs, inverse)
    for k, n in _offsets(indice_pair_num, subm):
        rows_in, grad_out = p_in[k, :n], out_bp.index_select(0, p_out[k, :n])
        dw[:, k] = torch.mm(grad_out.T, features.index_select(0, rows_in))
        din.index_add_(0, rows_in, torch.mm(grad_out, w[:, k]))
    return din, dw.reshape(filters.shape)


def _on_cpu_in_torch(original: Callable[..., Any], cpu: Callable[..., Any]) -> Callable[..., Any]:
    """``original`` for CUDA tensors and for fused bias/activation (which spconv refuses on CPU anyway); ``cpu``
    on one thread otherwise. spconv's ``algo`` / ``timer`` arguments only choose among its CUDA kernels."""

    @functools.wraps(original)
    def dispatch(features: torch.Tensor, *args: Any, **kwargs: Any) -> Any:
        fused = kwargs.get("bias") is not None or kwargs.get("act_type", _no_activation()) != _no_activation()
        if features.is_cuda or fused:
            return original(features, *args, **kwargs)
        with torch_threads(1):
            return cpu(features, *args)

    dispatch.__pc2d_patched__ = True  # type: ignore[attr-defined]
    return dispatch


@functools.cache
def _no_activation() -> Any:
    import cumm.tensorview as tv

    return tv.gemm.Activation.None_


def _stream_or_zero(original: Callable[[], int]) -> Callable[[], int]:
    @functools.wraps(original)
    def get_current_stream() -> int:
        return original() if torch.cuda.is_available() else 0

    get_current_stream.__pc2d_patched__ = True  # type: ignore[attr-defined]
    return get_current_stream


@functools.cache
def apply_cpu_fixes() -> None:
    """Patch spconv's CPU defects in place (idempotent); call before running a spconv model on CPU."""
    import spconv.pytorch.cppcore as cppcore
    import spconv.pytorch.hash as sphash
    import spconv.pytorch.ops as ops
    import spconv.pytorch.utils as sputils

    patched = _stream_or_zero(cppcore.get_current_stream)
    for module in (cppcore, ops, sphash, sputils):
        module.get_current_stream = patched
    if not getattr(ops.indice_conv, "__pc2d_patched__", False):
        ops.indice_conv = _on_cpu_in_torch(ops.indice_conv, cpu_indice_conv)
        ops.indice_conv_backward = _on_cpu_in_torch(ops.indice_conv_backward, cpu_indice_conv_backward)


@dataclass(frozen=True)
class Backend:
    """What the network needs from a sparse-conv library."""

    name: str
    module: Any  # the library's torch namespace (spconv.pytorch)

    def sparse_tensor(self, feats: torch.Tensor, coords: torch.Tensor, batch_size: int) -> Any:
        """Sparse tensor from features (M, C) and int coords (M, 4) = [batch, x, y, z] (all >= 0)."""
        shape = (coords[:, 1:].max(0).values + 1).tolist() if len(coords) else [1, 1, 1]
        # pad the grid to a multiple of 16 so four stride-2 levels stay aligned
        shape = [int(-(-s // 16) * 16) for s in shape]
        # spconv's C++ index code walks raw pointers: non-contiguous coords (e.g. from nonzero()) give wrong pairs
        return self.module.SparseConvTensor(feats.contiguous(), coords.int().contiguous(), shape, batch_size)

    def features(self, x: Any) -> torch.Tensor:
        return x.features

    def replace_features(self, x: Any, feats: torch.Tensor) -> Any:
        return x.replace_feature(feats)

    def sequential(self, *layers: nn.Module) -> nn.Module:
        return self.module.SparseSequential(*layers)

    def subm(self, cin: int, cout: int, k: int, key: str | None, bias: bool = False) -> nn.Module:
        """Submanifold conv: output sites = input sites."""
        return self.module.SubMConv3d(cin, cout, kernel_size=k, padding=k // 2, bias=bias, indice_key=key)

    def down(self, cin: int, cout: int, key: str) -> nn.Module:
        """Strided conv k2 s2; ``key`` names the index pairs that the matching ``up`` reuses."""
        return self.module.SparseConv3d(cin, cout, kernel_size=2, stride=2, bias=False, indice_key=key)

    def up(self, cin: int, cout: int, key: str) -> nn.Module:
        """Inverse of the ``down`` conv with the same ``key``: back to its exact input sites."""
        return self.module.SparseInverseConv3d(cin, cout, kernel_size=2, bias=False, indice_key=key)

    def prepare(self, device: torch.device | str) -> None:
        """Device-specific set-up (the spconv CPU fixes; nothing on CUDA)."""
        if self.name == "spconv" and torch.device(device).type == "cpu":
            apply_cpu_fixes()


def get_backend(name: str = "spconv") -> Backend:
    """The named backend; a clear error when its library is missing."""
    if name == "spconv":
        try:
            import spconv.pytorch as sp
        except ImportError as e:  # pragma: no cover - spconv is a hard dependency
            raise MissingDependencyError("spconv is not installed: pip install spconv (CPU) or spconv-cu12x") from e
        return Backend("spconv", sp)
    raise ConfigError(f"unknown model.backend {name!r}; known: {', '.join(BACKENDS)}")
