"""MinkUNet written against the ``Backend`` interface, in two layouts of the same U-Net.

Both: a submanifold stem; 4 encoder stages (strided conv k2 s2, then residual blocks); 4 decoder stages (inverse
conv sharing the encoder's ``indice_key`` so it lands exactly on the encoder's sites, concatenation with the
skip, residual blocks); a 1x1 classifier. ``spunet`` (Pointcept's SpUNet): one stem conv of ``stem_kernel``, the
strided conv changes the width. ``mmdet3d`` (mmdet3d's ``MinkUNetBackbone``, from SPVNAS, the paper's model):
two 3^3 stem convs, the strided conv keeps the width and the stage's first block changes it
(docs/paper-fidelity.md, "3D model"). BatchNorm eps 1e-3, momentum 0.01 (a higher momentum for the
few-iteration CPU presets, whose running statistics would otherwise stay near their init).
"""

from __future__ import annotations

import torch
from torch import nn

from pc2d.models3d.backend import Backend, get_backend
from pc2d.models3d.config import ARCHS, FEATURES, ModelConfig


def _norm(c: int, momentum: float) -> nn.Module:
    return nn.BatchNorm1d(c, eps=1e-3, momentum=momentum)


class BasicBlock(nn.Module):
    """Two 3^3 submanifold convs with a residual (1x1 projection when the width changes)."""

    def __init__(self, bk: Backend, cin: int, cout: int, key: str, bn_momentum: float):
        super().__init__()
        self.bk = bk
        self.conv = bk.sequential(bk.subm(cin, cout, 3, key), _norm(cout, bn_momentum), nn.ReLU(inplace=True),
                                  bk.subm(cout, cout, 3, key), _norm(cout, bn_momentum))
        self.proj = None if cin == cout else bk.sequential(bk.subm(cin, cout, 1, None), _norm(cout, bn_momentum))
        self.relu = nn.ReLU(inplace=True)

    def forward(self, x):  # type: ignore[no-untyped-def]
        skip = self.bk.features(x if self.proj is None else self.proj(x))
        out = self.conv(x)
        return self.bk.replace_features(out, self.relu(self.bk.features(out) + skip))


class MinkUNet(nn.Module):
    """Sparse U-Net over voxels: ``forward(feats (M,C), coords (M,4) [b,x,y,z], batch_size) -> logits (M,K)``."""

    def __init__(self, in_channels: int, num_classes: int, width: int, channels: tuple[int, ...],
                 layers: tuple[int, ...], stem_kernel: int = 5, backend: str = "spconv", bn_momentum: float = 0.01,
                 layout: str = "spunet"):
        super().__init__()
        if len(channels) != 8 or len(layers) != 8:
            raise ValueError("MinkUNet needs 8 channel and 8 layer entries (4 encoder + 4 decoder stages)")
        bk = self.bk = get_backend(backend)
        bn = bn_momentum
        mmdet3d = layout == "mmdet3d"
        stem = [(in_channels, width, stem_kernel)] if not mmdet3d else [(in_channels, width, 3), (width, width, 3)]
        self.stem = bk.sequential(*(m for cin, cout, k in stem
                                    for m in (bk.subm(cin, cout, k, "stem"), _norm(cout, bn), nn.ReLU(inplace=True))))
        self.down, self.enc, self.up, self.dec = (nn.ModuleList() for _ in range(4))
        enc_c, dec_c = width, channels[-1]
        for s in range(4):
            key = f"spconv{s + 1}"
            down_c = enc_c if mmdet3d else channels[s]
            self.down.append(bk.sequential(bk.down(enc_c, down_c, key), _norm(down_c, bn), nn.ReLU(inplace=True)))
            self.enc.append(nn.Sequential(*(BasicBlock(bk, down_c if i == 0 else channels[s], channels[s],
                                                       f"subm{s + 1}", bn) for i in range(layers[s]))))
            # decoder stage s (run in reverse order) goes from the level below back to encoder level s
            below = channels[len(channels) - s - 2]
            self.up.append(bk.sequential(bk.up(below, dec_c, key), _norm(dec_c, bn), nn.ReLU(inplace=True)))
            n = layers[len(channels) - s - 1]
            self.dec.append(nn.Sequential(*(BasicBlock(bk, dec_c + enc_c if i == 0 else dec_c, dec_c, f"subm{s}", bn)
                                            for i in range(n))))
            enc_c, dec_c = channels[s], below
        self.head = bk.subm(channels[-1], num_classes, 1, None, bias=True)
        self.num_classes = num_classes

    def forward(self, feats: torch.Tensor, coords: torch.Tensor, batch_size: int) -> torch.Tensor:
        bk = self.bk
        x = self.stem(bk.sparse_tensor(feats, coords, batch_size))
        skips = [x]
        for down, enc in zip(self.down, self.enc):
            x = enc(down(x))
            skips.append(x)
        x = skips.pop()
        for s in reversed(range(4)):
            x = self.up[s](x)
            skip = skips.pop()
            x = self.dec[s](bk.replace_features(x, torch.cat([bk.features(x), bk.features(skip)], 1)))
        return bk.features(self.head(x))


def build_minkunet(cfg: ModelConfig, features: str, num_classes: int) -> MinkUNet:
    """The network of a config: ``cfg.arch`` from ``ARCHS``, input width from the feature set."""
    width, channels, layers = ARCHS[cfg.arch]
    return MinkUNet(FEATURES[features], num_classes, width, channels, layers, cfg.stem_kernel, cfg.backend,
                    cfg.bn_momentum, cfg.layout)
