"""How a stage runs: its process under ``torchrun``, its device, its CPU threads, its precision, its shuffling.

Every trainer (``models2d.train``, ``models3d.train``, ``models3d.self_train``) and the fusion (``fusion.run``)
take these from here, so that a setting means the same in every stage:

- **torchrun**: ``RANK`` / ``WORLD_SIZE`` / ``LOCAL_RANK`` give ``dist_env()``; ``process_group`` joins the group
  (gloo on CPU, nccl on CUDA) when the world has several processes and leaves it at the end; ``sync_buffers``
  gives every rank rank 0's buffers (BatchNorm running statistics drift per rank between DDP's broadcasts).
  One entry per stage: ``torchrun --nproc_per_node N -m pc2d.cli train-2d|train-3d|pseudo-label ...``.
- **device**: ``resolve_device``: ``auto`` is this rank's GPU when CUDA is there, else the CPU; ``cuda`` is this
  rank's GPU; asking for CUDA where there is none is a ConfigError.
- **threads**: ``torch_threads(n)`` runs a block on ``n`` torch CPU threads and restores the caller's setting
  (the OpenMP wait policy is set when pc2d is imported, ``pc2d/__init__.py``: it must precede torch).
- **mixed precision**: one option, ``amp`` (``auto``, ``bf16``, ``bf16-native``, ``fp16``, ``none``), in the 2D
  training, the pseudo-labelling and the 3D training configs; ``autocast_dtype`` says what it means on a device.
- **seeded shuffling**: ``epoch_order``: position k of a run's stream of samples is item
  ``permutation(k // n)[k % n]``, so batches depend only on (seed, iteration, rank) and a resumed run sees the
  batches of the uninterrupted one.
"""

from __future__ import annotations

import contextlib
import functools
import os
import warnings
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from pc2d.errors import ConfigError

if TYPE_CHECKING:  # torch is imported where it is used: the configs read AMP without loading torch
    import torch
    from torch import nn

AMP = ("auto", "bf16", "bf16-native", "fp16", "none")  # the values of every stage's ``amp`` option


@dataclass(frozen=True)
class DistInfo:
    """This process under torchrun: (0, 1, 0) outside it."""

    rank: int = 0
    world: int = 1
    local_rank: int = 0

    @property
    def main(self) -> bool:
        """Rank 0 writes checkpoints, logs and records; the other ranks only compute."""
        return self.rank == 0


def dist_env() -> DistInfo:
    """Rank, world size and local rank from the torchrun environment."""
    env = os.environ
    return DistInfo(int(env.get("RANK", 0)), int(env.get("WORLD_SIZE", 1)), int(env.get("LOCAL_RANK", 0)))


def resolve_device(name: str) -> torch.device:
    """The torch device of a ``device`` setting for this process: ``auto`` and ``cuda`` mean this rank's GPU
    (``LOCAL_RANK``), ``auto`` the CPU without CUDA; CUDA asked for where there is none is refused."""
    import torch

    local_rank = dist_env().local_rank
    if name == "auto":
        return torch.device(f"cuda:{local_rank}" if torch.cuda.is_available() else "cpu")
    device = torch.device(name)
    if device.type == "cuda":
        if not torch.cuda.is_available():
            raise ConfigError(f"device={name} but CUDA is not available (use device=cpu or device=auto)")
        if device.index is None:
            return torch.device("cuda", local_rank)
    return device


@contextlib.contextmanager
def process_group(device: str | torch.device) -> Iterator[DistInfo]:
    """Join the torchrun process group for the block (gloo on CPU, nccl on CUDA) and leave it after a final
    barrier; alone, or inside a group someone else created, it only says who this process is."""
    import torch
    import torch.distributed as dist

    info = dist_env()
    joins = info.world > 1 and dist.is_available() and not dist.is_initialized()
    if joins:
        dist.init_process_group("nccl" if torch.device(device).type == "cuda" else "gloo")
    try:
        yield info
        if joins:
            dist.barrier()
    finally:
        if joins:
            dist.destroy_process_group()


def barrier() -> None:
    """Wait for every rank when a process group is up; no-op alone."""
    import torch.distributed as dist

    if dist.is_available() and dist.is_initialized():
        dist.barrier()


def sync_buffers(model: nn.Module) -> None:
    """Give every rank rank 0's buffers (BatchNorm running statistics), so that all end with identical models."""
    import torch.distributed as dist

    if dist.is_available() and dist.is_initialized() and dist.get_world_size() > 1:
        for buffer in model.buffers():
            dist.broadcast(buffer, src=0)


def wrap_ddp(model: nn.Module, device: torch.device, find_unused_parameters: bool = False) -> nn.Module:
    """``model`` in DistributedDataParallel when several processes train it; itself alone."""
    from torch import nn

    if dist_env().world <= 1:
        return model
    return nn.parallel.DistributedDataParallel(model, device_ids=[device.index] if device.type == "cuda" else None,
                                               find_unused_parameters=find_unused_parameters)


@contextlib.contextmanager
def torch_threads(n: int) -> Iterator[None]:
    """Run with ``n`` torch CPU threads (0: unchanged), restoring the caller's setting afterwards."""
    import torch

    before = torch.get_num_threads()
    if n > 0:
        torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def check_amp(amp: str, key: str = "amp") -> None:
    """Refuse an ``amp`` value outside ``AMP`` by its key."""
    if amp not in AMP:
        raise ConfigError(f"{key} must be one of {', '.join(AMP)}, got {amp!r}")


def autocast_dtype(amp: str, device: torch.device, cpu: bool = True) -> torch.dtype | None:
    """The autocast dtype of ``amp`` on ``device``; None means fp32.

    CUDA: ``auto`` is bf16 where supported, else fp16; ``none`` is fp32. CPU: bf16 only when asked for
    (``amp=bf16``: 1.4x faster SegFormer-b0 training steps on CPUs with AVX512-BF16, benchmarks/amp2d.py; a warning
    where the CPU has no native bf16, which makes it many times slower), else
    fp32, so that CPU runs stay reproducible; ``cpu=False`` (the 3D model: spconv's CPU kernels are fp32) keeps
    fp32 on the CPU whatever ``amp`` says. ``bf16-native`` is bf16 where the device computes it natively (a CPU
    with AVX512-BF16 or AMX, a CUDA GPU that supports it) and fp32 elsewhere: a preset that a laptop without
    native bf16 also runs, where bf16 would be many times slower, not faster.
    """
    import torch

    check_amp(amp)
    if device.type != "cuda":
        if amp == "bf16" and cpu:
            warn_if_bf16_emulated()
            return torch.bfloat16
        return torch.bfloat16 if amp == "bf16-native" and cpu and cpu_has_bf16() else None
    if amp == "none":
        return None
    if amp == "auto":
        return torch.bfloat16 if torch.cuda.is_bf16_supported() else torch.float16
    if amp == "bf16-native":
        return torch.bfloat16 if torch.cuda.is_bf16_supported() else None
    return {"bf16": torch.bfloat16, "fp16": torch.float16}[amp]


def cpu_has_bf16() -> bool:
    """Whether this CPU computes bf16 natively (AVX512-BF16 or AMX); without it torch emulates bf16 in fp32."""
    import torch

    caps = torch.cpu.get_capabilities()
    return bool(caps.get("avx512_bf16") or caps.get("amx_bf16"))


@functools.cache
def warn_if_bf16_emulated() -> None:
    """Say once that ``amp=bf16`` on a CPU without native bf16 is much slower than fp32, not faster."""
    if not cpu_has_bf16():
        warnings.warn("amp=bf16 on a CPU without AVX512-BF16 or AMX: torch emulates bf16 here, and SegFormer-b0 "
                      "ran 14x slower in training and 13x slower in inference than fp32 on such a CPU "
                      "(benchmarks/results/amp2d_avx2.json); amp=none is the fast choice", stacklevel=3)


def autocast(dtype: torch.dtype | None, device: torch.device) -> contextlib.AbstractContextManager:
    """Autocast to ``dtype`` on ``device`` (from ``autocast_dtype``); no autocast for None (fp32)."""
    import torch

    return torch.autocast(device.type, dtype=dtype) if dtype is not None else contextlib.nullcontext()


def grad_scaler(dtype: torch.dtype | None, device: torch.device) -> torch.amp.GradScaler:
    """The loss scaler of a run: on for fp16 only (bf16 and fp32 have fp32's exponent range)."""
    import torch

    return torch.amp.GradScaler(device.type, enabled=dtype == torch.float16)


def epoch_order(positions: Iterable[int], n: int, permutation: Callable[[int], Sequence[int]]) -> list[int]:
    """Items at ``positions`` of an endless stream of epochs over ``n`` items, epoch e in the order
    ``permutation(e)`` (a seeded permutation of range(n)): every item once per epoch, no repeats within one."""
    orders: dict[int, Sequence[int]] = {}
    out = []
    for k in positions:
        epoch = k // n
        if epoch not in orders:
            orders[epoch] = permutation(epoch)
        out.append(int(orders[epoch][k % n]))
    return out
