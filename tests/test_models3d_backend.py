"""spconv on CPU, with pc2d's fixes, equals dense conv3d / conv_transpose3d, forward and backward, every time."""

import pytest
import torch
import torch.nn.functional as F

from pc2d.models3d.backend import apply_cpu_fixes, get_backend

GRID = 12
REPEATS = 8


def _sites(gen: torch.Generator, batch: int = 2, fill: float = 0.35) -> torch.Tensor:
    """Random active sites (M, 4) = [b, x, y, z] in a GRID^3 grid."""
    occ = torch.rand(batch, GRID, GRID, GRID, generator=gen) < fill
    return torch.nonzero(occ).int()


def _dense(feats: torch.Tensor, coords: torch.Tensor, batch: int) -> torch.Tensor:
    """Scatter sparse features into a dense (B, C, G, G, G) tensor (differentiable in feats)."""
    out = feats.new_zeros(batch, GRID, GRID, GRID, feats.shape[1])
    out = out.index_put((coords[:, 0].long(), coords[:, 1].long(), coords[:, 2].long(), coords[:, 3].long()), feats)
    return out.permute(0, 4, 1, 2, 3)


def _at(dense: torch.Tensor, coords: torch.Tensor) -> torch.Tensor:
    """Read a dense (B, C, ...) tensor at sparse coords -> (M, C)."""
    c = coords.long()
    return dense.permute(0, 2, 3, 4, 1)[c[:, 0], c[:, 1], c[:, 2], c[:, 3]]


def _check(a: torch.Tensor, b: torch.Tensor) -> None:
    assert a.shape == b.shape
    torch.testing.assert_close(a, b, atol=2e-4, rtol=1e-4)


@pytest.fixture(scope="module")
def backend():
    torch.set_num_threads(2)
    apply_cpu_fixes()
    return get_backend("spconv")


@pytest.mark.parametrize("rep", range(REPEATS))
def test_submanifold_conv_equals_dense(backend, rep: int) -> None:
    gen = torch.Generator().manual_seed(100 + rep)
    coords = _sites(gen)
    feats = torch.randn(len(coords), 8, generator=gen, requires_grad=True)
    conv = backend.subm(8, 12, 3, key="t")
    x = backend.sparse_tensor(feats, coords, 2)
    out = conv(x)
    grad = torch.randn(out.features.shape, generator=gen)
    (out.features * grad).sum().backward()

    feats_d = feats.detach().clone().requires_grad_(True)
    w = conv.weight.detach().clone().requires_grad_(True)  # (out, k, k, k, in)
    ref = _at(F.conv3d(_dense(feats_d, coords, 2), w.permute(0, 4, 1, 2, 3), padding=1), coords)
    (ref * grad).sum().backward()

    assert torch.equal(out.indices, coords)
    _check(out.features, ref)
    _check(feats.grad, feats_d.grad)
    _check(conv.weight.grad, w.grad)


@pytest.mark.parametrize("rep", range(REPEATS))
def test_strided_and_inverse_conv_equal_dense(backend, rep: int) -> None:
    gen = torch.Generator().manual_seed(200 + rep)
    coords = _sites(gen)
    feats = torch.randn(len(coords), 8, generator=gen, requires_grad=True)
    down, up = backend.down(8, 12, key="d"), backend.up(12, 8, key="d")
    mid = down(backend.sparse_tensor(feats, coords, 2))
    out = up(mid)
    g_mid = torch.randn(mid.features.shape, generator=gen)
    g_out = torch.randn(out.features.shape, generator=gen)
    ((mid.features * g_mid).sum() + (out.features * g_out).sum()).backward()

    feats_d = feats.detach().clone().requires_grad_(True)
    wd = down.weight.detach().clone().requires_grad_(True)
    wu = up.weight.detach().clone().requires_grad_(True)
    mid_dense = F.conv3d(_dense(feats_d, coords, 2), wd.permute(0, 4, 1, 2, 3), stride=2)
    # the inverse conv only sees the sparse output sites of the down conv (zero elsewhere)
    occ = _dense(torch.ones(len(coords), 1), coords, 2)
    active = F.max_pool3d(occ, 2) > 0
    up_dense = F.conv_transpose3d(mid_dense * active, wu.permute(4, 0, 1, 2, 3), stride=2)
    ref_mid, ref_out = _at(mid_dense, mid.indices), _at(up_dense, coords)
    ((ref_mid * g_mid).sum() + (ref_out * g_out).sum()).backward()

    assert len(mid.indices) == int(active.sum())
    assert torch.equal(out.indices, coords)
    _check(mid.features, ref_mid)
    _check(out.features, ref_out)
    _check(feats.grad, feats_d.grad)
    _check(down.weight.grad, wd.grad)
    _check(up.weight.grad, wu.grad)


def test_fixes_are_idempotent() -> None:
    import spconv.pytorch.ops as ops

    apply_cpu_fixes()
    apply_cpu_fixes()
    for fn in (ops.indice_conv, ops.indice_conv_backward):
        assert fn.__pc2d_patched__ and not getattr(fn.__wrapped__, "__pc2d_patched__", False)
    assert ops.get_current_stream() == (torch.cuda.current_stream().cuda_stream if torch.cuda.is_available() else 0)


@pytest.mark.parametrize("subm", [True, False])
def test_torch_loop_is_spconvs_loop_bit_for_bit(backend, subm: bool) -> None:
    """The torch gather-GEMM-scatter gives spconv's own numbers (its loop, one thread), forward and backward."""
    import spconv.pytorch.ops as ops

    from pc2d.runtime import torch_threads

    gen = torch.Generator().manual_seed(300 + subm)
    coords = _sites(gen)
    feats = torch.randn(len(coords), 8, generator=gen)
    conv = backend.subm(8, 12, 3, key="b") if subm else backend.down(8, 12, key="b")
    out = conv(backend.sparse_tensor(feats, coords, 2))  # builds the index pairs
    pairs, counts = out.indice_dict["b"].indice_pairs, out.indice_dict["b"].indice_pair_num
    n_out = len(out.indices)
    grad = torch.randn(n_out, 12, generator=gen)
    with torch_threads(1):
        ref = ops.indice_conv.__wrapped__(feats, conv.weight.detach(), pairs, counts, n_out, False, subm)
        ref_bp = ops.indice_conv_backward.__wrapped__(feats, conv.weight.detach(), grad, pairs, counts, False, subm)
    assert torch.equal(ops.indice_conv(feats, conv.weight.detach(), pairs, counts, n_out, False, subm), ref)
    for a, b in zip(ops.indice_conv_backward(feats, conv.weight.detach(), grad, pairs, counts, False, subm), ref_bp):
        assert torch.equal(a, b)


def test_unknown_and_missing_backends_are_clear() -> None:
    from pc2d.errors import ConfigError, MissingDependencyError

    with pytest.raises(ConfigError, match="unknown model.backend"):
        get_backend("torchsparse")
    with pytest.raises((MissingDependencyError, ConfigError), match="minkowski"):
        get_backend("minkowski")
