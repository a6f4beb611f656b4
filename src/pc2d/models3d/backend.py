"""The sparse-convolution backend behind one interface: spconv 2.x, the only one wired (``model.backend``).

The network (``minkunet.py``) only calls the functions of a ``Backend``: build a sparse tensor, read/replace its
features, and make the three convolution kinds (submanifold, strided down, inverse up). Another library would
be one more ``Backend`` and one config value (``model.backend``), like mmdet3d's ``sparseconv_backend``.

spconv's CPU wheel has two defects, worked around by ``apply_cpu_fixes``:

1. backward calls ``torch.cuda.current_stream()`` unconditionally (``cppcore.get_current_stream``), which
   raises "Torch not compiled with CUDA enabled" on a CPU-only torch (upstream issue spconv#366) -> return
   stream 0 when CUDA is absent;
2. its native gather-GEMM-scatter loop (``ops.indice_conv`` / ``indice_conv_backward`` with CPU features) is
   wrong on several threads: its compiled gather / scatter-add (``SpconvOps.gather_cpu`` / ``scatter_add_cpu``)
   share torch's OpenMP threads and return wrong rows when there are two (a demo-sized submanifold conv: wrong on
   every try), and its many small ``mm`` calls spin in OpenMP barriers when other processes share the cores (a
   small U-Net step went from 0.4 s to 8 s) -> the loop runs on one thread, where it is exact (measured
   bit-identical to the same loop in torch ops; ``tests/test_models3d_backend.py`` compares a demo-sized conv on a
   two-thread process with a plain per-pair loop); the rest of the network (BatchNorm, ReLU, the loss) keeps
   torch's thread count.

Both only touch CPU code paths: CUDA tensors never reach the patched loop, and the stream patch defers to the
original function whenever CUDA is available. The tests also check the result against dense ``conv3d`` /
``conv_transpose3d``, forward and backward, many times.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any, Callable

import torch
from torch import nn

from pc2d.errors import ConfigError, MissingDependencyError
from pc2d.runtime import torch_threads

BACKENDS = ("spconv",)


def _single_threaded_on_cpu(fn: Callable[..., Any]) -> Callable[..., Any]:
    @functools.wraps(fn)
    def wrapper(features: torch.Tensor, *args: Any, **kwargs: Any) -> Any:
        if features.is_cuda:
            return fn(features, *args, **kwargs)
        with torch_threads(1):
            return fn(features, *args, **kwargs)

    wrapper.__pc2d_patched__ = True  # type: ignore[attr-defined]
    return wrapper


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
        ops.indice_conv = _single_threaded_on_cpu(ops.indice_conv)
        ops.indice_conv_backward = _single_threaded_on_cpu(ops.indice_conv_backward)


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
