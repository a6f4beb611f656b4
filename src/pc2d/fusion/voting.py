"""Accumulating back-projected scores into per-point votes, and turning them into labels.

Per point: the summed class scores of every view and ensemble member (fp32; on the CPU ``index_put_`` with
``accumulate`` on one thread, 1.7x faster than ``index_add_`` and than itself on two threads), the hard votes
(per view and member, one vote for the class of the pixel's argmax), and the number of views that saw it.
The label is the argmax of the summed scores (the paper's "most voted" on accumulated scores) or, by option,
of the votes; confidence is the winning class's share of the point's summed scores (1/C .. 1; 0 if unseen),
or (``confidence="background_lead"``) the label's share minus class 0's: the 2D models' class 0 holds every
unmapped class (buildings, poles, fences), so a point that also scores high on it is likely one of those, even
when another class wins the vote (-1 .. 1; 0 if unseen).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from pc2d.fusion.objects import object_vote
from pc2d.fusion.prior import mix_prior
from pc2d.runtime import torch_threads


@dataclass
class FusionResult:
    """Per-point pseudo-labelling of one scene (internal ids of the target taxonomy; 0 = ignore)."""

    scores: np.ndarray  # (N, C) float32 summed class scores
    votes: np.ndarray  # (N, C) int32 hard votes
    label: np.ndarray  # (N,) int64
    seen: np.ndarray  # (N,) int32 number of views that saw the point
    confidence: np.ndarray  # (N,) float32
    # (N, C) float32 fused class distributions the label is the argmax of (prior and smoothing included; rows of
    # unseen points zero); only with finalize's keep_distribution, and never stored per scene
    distribution: np.ndarray | None = None


class Accumulator:
    """Running per-point sums of one scene's views."""

    def __init__(self, num_points: int, num_classes: int, device: torch.device | str):
        self.num_classes = num_classes
        self.scores = torch.zeros(num_points, num_classes, dtype=torch.float32, device=device)
        self.votes = torch.zeros(num_points * num_classes, dtype=torch.int32, device=device)
        self.seen = torch.zeros(num_points, dtype=torch.int32, device=device)

    def add(self, point_index: Tensor, pixel_index: Tensor, scores: Tensor, argmaxes: list[Tensor]) -> None:
        """Add one view: ``scores`` (H*W, C) weighted ensemble scores, ``argmaxes`` one (H*W,) per member.

        ``point_index`` holds each seen point once (a point falls in one pixel per view), so every point's
        sums take one term per view in view order, whatever order the points come in.
        """
        if point_index.numel() == 0:
            return
        rows = scores.index_select(0, pixel_index)
        if self.scores.is_cuda:
            self.scores.index_add_(0, point_index, rows)
        else:  # the serial CPU index_put_ is ~1.7x faster than index_add_; with 2 threads it is slower
            with torch_threads(1):
                self.scores.index_put_((point_index,), rows, accumulate=True)
        ones = torch.ones_like(point_index, dtype=torch.int32)
        for am in argmaxes:
            self.votes.index_add_(0, point_index * self.num_classes + am.index_select(0, pixel_index), ones)
        self.seen.index_add_(0, point_index, ones)

    def scatter_rows(self, order: Tensor) -> None:
        """Move row ``i`` of every accumulator to row ``order[i]`` (a permutation: cell order -> scene order)."""
        self.scores = torch.empty_like(self.scores).index_copy_(0, order, self.scores)
        votes = self.votes.view(-1, self.num_classes)
        self.votes = torch.empty_like(votes).index_copy_(0, order, votes).view(-1)
        self.seen = torch.empty_like(self.seen).index_copy_(0, order, self.seen)


def normalised(scores: Tensor) -> Tensor:
    """Each point's scores as a distribution over classes (all zero where the point was never seen)."""
    total = scores.sum(1, keepdim=True)
    return torch.where(total > 0, scores / total.clamp_min(1e-12), torch.zeros_like(scores))


def knn(points: np.ndarray, queries: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Distances and indices (Q, k) of the ``k`` nearest ``points`` of every query (pykdtree)."""
    from pykdtree.kdtree import KDTree

    dist, idx = KDTree(np.ascontiguousarray(points, np.float32)).query(
        np.ascontiguousarray(queries, np.float32), k=k)
    return dist.reshape(len(queries), k), idx.reshape(len(queries), k).astype(np.int64)


def smooth_scores(points: np.ndarray, probs: Tensor, seen: Tensor, k: int, radius: float,
                  self_weight: float) -> Tensor:
    """Beyond the paper: average each seen point's class distribution with its ``k`` nearest seen neighbours.

    Views see a surface patch's points with independent errors; neighbours within ``radius`` are very likely of
    the same class, so their averaged distributions outvote isolated mistakes (salt-and-pepper labels at object
    borders and on thin structures). Neighbours are weighted by how many views saw them (evidence), the point
    itself by ``self_weight`` times its own. Unseen points stay all-zero.
    """
    sel = torch.nonzero(seen > 0).squeeze(1)
    if sel.numel() <= 1:
        return probs
    kk = min(k + 1, sel.numel())
    pts = np.asarray(points)[sel.cpu().numpy()]
    dist, nn = knn(pts, pts, kk)
    nn_t = torch.from_numpy(nn).to(probs.device)
    weight = seen[sel][nn_t].float() * torch.from_numpy(dist <= radius).to(probs.device)
    weight[:, 0] = seen[sel].float() * self_weight  # first neighbour = the point itself
    p = probs[sel]
    smoothed = (p[nn_t] * weight[..., None]).sum(1)
    out = probs.clone()
    out[sel] = normalised(smoothed)
    return out


def fill_unseen(points: np.ndarray, probs: Tensor, seen: Tensor, k: int) -> Tensor:
    """Unseen points take the mean class distribution of their ``k`` nearest seen points."""
    seen_idx = torch.nonzero(seen > 0).squeeze(1)
    unseen_idx = torch.nonzero(seen == 0).squeeze(1)
    if seen_idx.numel() == 0 or unseen_idx.numel() == 0:
        return probs
    pts = np.asarray(points)
    kk = min(k, seen_idx.numel())
    _, nn = knn(pts[seen_idx.cpu().numpy()], pts[unseen_idx.cpu().numpy()], kk)
    neighbours = seen_idx[torch.from_numpy(nn).to(probs.device)]
    out = probs.clone()
    out[unseen_idx] = probs[neighbours].mean(1)
    return out


def finalize(acc: Accumulator, points: np.ndarray, label_from: str = "scores", fill_unseen_k: int = 0,
             smooth_k: int = 0, smooth_radius: float = 0.3, smooth_self: float = 1.0,
             confidence: str = "share", prior: Tensor | None = None, prior_weight: float = 0.0,
             keep_distribution: bool = False, object_voxel: float = 0.0,
             thing_ids: list[int] | None = None) -> FusionResult:
    """Labels and confidences from the accumulators (see the module docstring for the rules); ``prior``, a 3D
    model's (N, C) distributions, is mixed into the seen points' with ``prior_weight`` (``fusion.prior``);
    ``object_voxel`` > 0: one thing class of ``thing_ids`` per object (``fusion.objects``), last;
    ``keep_distribution``: the result holds the fused distributions too (``fusion.write_distributions``)."""
    votes = acc.votes.view(-1, acc.num_classes)
    probs = normalised(acc.scores)
    if prior is not None and prior_weight > 0:
        probs = mix_prior(probs, prior.to(probs.device), prior_weight)
    if smooth_k > 0:
        probs = smooth_scores(points, probs, acc.seen, smooth_k, smooth_radius, smooth_self)
    if fill_unseen_k > 0:
        probs = fill_unseen(points, probs, acc.seen, fill_unseen_k)
    if object_voxel > 0 and thing_ids:
        probs = object_vote(points, probs, thing_ids, object_voxel)
    if label_from == "votes":
        # vote counts decide; the score distribution (< 1 per class) only breaks ties
        label = (votes.double() + probs.double() * (1 - 1e-6)).argmax(1)
    else:
        label = probs.argmax(1)
    has = probs.sum(1) > 0
    label = torch.where(has, label, torch.zeros_like(label))
    if confidence == "background_lead":
        conf = probs.gather(1, label[:, None])[:, 0] - probs[:, 0]
    else:
        conf, _ = probs.max(1)
    return FusionResult(
        scores=acc.scores.cpu().numpy(),
        votes=votes.cpu().numpy(),
        label=label.cpu().numpy().astype(np.int64),
        seen=acc.seen.cpu().numpy(),
        confidence=conf.float().cpu().numpy(),
        distribution=probs.float().cpu().numpy() if keep_distribution else None,
    )
