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
    for fn in (ops.indice_conv, ops.indice_conv_backward):  # wrapped once
        assert fn.__pc2d_patched__ and not getattr(fn.__wrapped__, "__pc2d_patched__", False)
    assert ops.get_current_stream() == (torch.cuda.current_stream().cuda_stream if torch.cuda.is_available() else 0)


def _pair_loop(feats: torch.Tensor, weight: torch.Tensor, pairs: torch.Tensor, counts: torch.Tensor,
               n_out: int) -> torch.Tensor:
    """Reference sparse conv: out[o] += feats[i] @ W_k.T for every pair (i, o) of every kernel offset k."""
    w = weight.reshape(weight.shape[0], -1, weight.shape[-1])  # spconv's (out, offsets, in)
    out = feats.new_zeros(n_out, w.shape[0])
    for k, n in enumerate(counts.tolist()):
        i, o = pairs[0, k, :n].long(), pairs[1, k, :n].long()
        out.index_add_(0, o, feats[i] @ w[:, k].T)
    return out


def test_the_loop_is_right_on_two_threads_at_demo_size(backend) -> None:
    """spconv's compiled gather / scatter return wrong rows on two threads for a conv of this size (33k voxels):
    the fixed loop, called from a process on two threads, matches a plain per-pair loop."""
    gen = torch.Generator().manual_seed(7)
    coords = torch.nonzero(torch.rand(2, 48, 48, 24, generator=gen) < 0.3).int()
    feats = torch.randn(len(coords), 32, generator=gen)
    conv = backend.down(32, 32, key="big")
    assert torch.get_num_threads() == 2
    with torch.no_grad():
        out = conv(backend.sparse_tensor(feats, coords, 2))
    pairs, counts = out.indice_dict["big"].indice_pairs, out.indice_dict["big"].indice_pair_num
    ref = _pair_loop(feats, conv.weight, pairs, counts, len(out.indices))
    torch.testing.assert_close(out.features, ref, atol=1e-5, rtol=1e-5)


def test_unknown_and_missing_backends_are_clear() -> None:
    from pc2d.errors import ConfigError, MissingDependencyError

    with pytest.raises(ConfigError, match="unknown model.backend"):
        get_backend("torchsparse")
    with pytest.raises((MissingDependencyError, ConfigError), match="minkowski"):
        get_backend("minkowski")
