"""pc2d.runtime: one set-up for every stage under torchrun, one device rule, one precision option."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from pc2d.errors import ConfigError
from pc2d.runtime import AMP, autocast_dtype, dist_env, epoch_order, process_group, resolve_device, torch_threads


def test_dist_env_reads_torchrun_and_defaults_alone(monkeypatch) -> None:
    for key in ("RANK", "WORLD_SIZE", "LOCAL_RANK"):
        monkeypatch.delenv(key, raising=False)
    assert (dist_env().rank, dist_env().world, dist_env().local_rank, dist_env().main) == (0, 1, 0, True)
    monkeypatch.setenv("RANK", "3")
    monkeypatch.setenv("WORLD_SIZE", "4")
    monkeypatch.setenv("LOCAL_RANK", "1")
    assert (dist_env().rank, dist_env().world, dist_env().local_rank, dist_env().main) == (3, 4, 1, False)


@pytest.mark.skipif(torch.cuda.is_available(), reason="checks the refusal on a machine without CUDA")
def test_device_cuda_without_cuda_is_refused_and_auto_is_the_cpu() -> None:
    assert resolve_device("auto") == torch.device("cpu")
    assert resolve_device("cpu") == torch.device("cpu")
    with pytest.raises(ConfigError, match="CUDA is not available"):
        resolve_device("cuda")


def test_process_group_alone_is_only_who_we_are() -> None:
    with process_group("cpu") as info:
        assert info.world == 1 and not torch.distributed.is_initialized()


def test_threads_are_restored() -> None:
    before = torch.get_num_threads()
    with torch_threads(1):
        assert torch.get_num_threads() == 1
    assert torch.get_num_threads() == before


def test_one_amp_option_for_2d_and_3d() -> None:
    from pc2d.config import load_config
    from pc2d.models3d.config import Train3DConfig, validate

    cpu = torch.device("cpu")
    assert autocast_dtype("bf16", cpu) is torch.bfloat16  # 2D: bf16 on the CPU when asked
    assert autocast_dtype("bf16", cpu, cpu=False) is None  # 3D: spconv's CPU kernels are fp32
    assert all(autocast_dtype(a, cpu) is None for a in AMP if a != "bf16")
    assert load_config(Train3DConfig).amp == "none"
    with pytest.raises(ConfigError, match="amp"):
        validate(load_config(Train3DConfig, overrides=["amp=fp32"]))


@pytest.mark.parametrize("native", [False, True])
def test_bf16_on_a_cpu_that_emulates_it_is_a_warning(monkeypatch, native: bool) -> None:
    import warnings

    import pc2d.runtime as runtime

    monkeypatch.setattr(runtime, "cpu_has_bf16", lambda: native)
    runtime.warn_if_bf16_emulated.cache_clear()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for _ in range(2):
            assert autocast_dtype("bf16", torch.device("cpu")) is torch.bfloat16  # the user's choice stays
        autocast_dtype("none", torch.device("cpu"))
    said = [str(w.message) for w in caught if "emulates bf16" in str(w.message)]
    assert len(said) == (0 if native else 1), said  # once per process
    runtime.warn_if_bf16_emulated.cache_clear()


def test_a_3d_checkpoint_with_the_old_precision_key_reads_as_amp() -> None:
    from pc2d.config import load_config, to_dict
    from pc2d.models3d.checkpoint import checkpoint_config
    from pc2d.models3d.config import Train3DConfig

    old = to_dict(load_config(Train3DConfig))
    old["precision"] = old.pop("amp") and "bf16"
    assert checkpoint_config({"config": old}).amp == "bf16"


def test_epoch_order_visits_every_item_once_per_epoch() -> None:
    n = 7
    order = epoch_order(range(3 * n), n, lambda e: np.random.default_rng([5, e]).permutation(n))
    assert all(sorted(order[e * n:(e + 1) * n]) == list(range(n)) for e in range(3))
    assert order[:n] != order[n:2 * n]
