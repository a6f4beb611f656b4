"""Beyond the paper: one thing class per object in a scene's pseudo-labels.

The 2D vote labels each point alone, and on the demo's target it splits one vehicle between car, truck and other
vehicle (different views of one object see different parts of it). Points whose fused label is a thing class
(``pc2d.taxonomy.THING_CLASSES``) are grouped into objects, the connected components of the occupied cells of a
``voxel`` grid (26-neighbourhood), and every point of an object takes the thing class with the most fused score
summed over the object's points: its highest thing score is swapped with that class's, so its distribution keeps
its values and its confidence, and only the thing classes trade places.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor

from pc2d.scenes.geometry import voxel_keys

# the 13 cell offsets of a 26-neighbourhood that come after (0, 0, 0) in lexicographic order: each pair of
# neighbouring cells is linked once
_HALF_NEIGHBOURHOOD = np.array([(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)
                                if (i, j, k) > (0, 0, 0)], dtype=np.int64)


def voxel_components(points: np.ndarray, voxel: float) -> np.ndarray:
    """(N,) id of each point's connected component of occupied ``voxel`` cells (26-neighbourhood), 0..K-1."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    if len(points) == 0:
        return np.zeros(0, dtype=np.int64)
    cells = voxel_keys(points, voxel)[0] + 1  # >= 1, so every neighbour's coordinates stay >= 0
    span = tuple(cells.max(0) + 2)
    occupied, of_point = np.unique(np.ravel_multi_index(tuple(cells.T), span), return_inverse=True)
    coords = np.stack(np.unravel_index(occupied, span), 1)
    rows, cols = [], []
    for offset in _HALF_NEIGHBOURHOOD:
        near = np.ravel_multi_index(tuple((coords + offset).T), span)
        at = np.searchsorted(occupied, near).clip(max=len(occupied) - 1)
        hit = occupied[at] == near
        rows.append(np.nonzero(hit)[0])
        cols.append(at[hit])
    rows, cols = np.concatenate(rows), np.concatenate(cols)
    graph = coo_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)), shape=(len(occupied),) * 2)
    _, of_cell = connected_components(graph, directed=False)
    return of_cell[of_point.reshape(-1)].astype(np.int64)


def object_vote(points: np.ndarray, probs: Tensor, thing_ids: list[int], voxel: float) -> Tensor:
    """``probs`` (N, C) with every object's points relabelled to the object's thing class (module docstring);
    rows whose argmax is not a thing class, and all-zero rows, are kept."""
    things = torch.as_tensor(thing_ids, dtype=torch.long, device=probs.device)
    label = probs.argmax(1)
    sel = torch.nonzero(torch.isin(label, things) & (probs.sum(1) > 0)).squeeze(1)
    if sel.numel() == 0:
        return probs
    comp = torch.from_numpy(voxel_components(np.asarray(points)[sel.cpu().numpy()], voxel)).to(probs.device)
    thing_scores = probs[sel][:, things]
    totals = torch.zeros(int(comp.max()) + 1, len(thing_ids), dtype=probs.dtype, device=probs.device)
    totals.index_add_(0, comp, thing_scores)
    winner = things[totals.argmax(1)][comp]
    own = label[sel]
    out = probs.clone()
    out[sel, own] = probs[sel, winner]
    out[sel, winner] = probs[sel, own]
    return out
