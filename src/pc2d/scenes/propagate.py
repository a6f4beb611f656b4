"""nuScenes label propagation: key-frame ground truth to every sweep point by a K-NN majority vote."""

from __future__ import annotations

import numpy as np

NONE, ANNOTATED, PROPAGATED = 0, 1, 2


def knn_majority(sources: np.ndarray, source_labels: np.ndarray, queries: np.ndarray, k: int = 5,
                 chunk: int = 1 << 18) -> np.ndarray:
    """Label each query point with the majority label of its ``k`` nearest source points (pykdtree).

    Ties go to the tied label of the nearest neighbour (each vote counts 2, the nearest one gets +1). Queries
    run in chunks so that the vote table stays small on scenes of tens of millions of points.
    """
    from pykdtree.kdtree import KDTree

    k = min(k, len(sources))
    values, compact = np.unique(np.asarray(source_labels), return_inverse=True)
    compact = compact.ravel().astype(np.int32)
    tree = KDTree(np.ascontiguousarray(sources, dtype=np.float32))
    queries = np.ascontiguousarray(queries, dtype=np.float32)
    out = np.empty(len(queries), dtype=values.dtype)
    for lo in range(0, len(queries), chunk):
        _, nn = tree.query(queries[lo:lo + chunk], k=k)
        lab = compact[nn.reshape(-1, k)]  # (m, k) compact labels
        m, u = len(lab), len(values)
        rows = np.arange(m, dtype=np.int64)
        votes = 2 * np.bincount((rows[:, None] * u + lab).ravel(), minlength=m * u).reshape(m, u)
        votes[rows, lab[:, 0]] += 1
        out[lo:lo + m] = values[votes.argmax(axis=1)]
    return out


def propagate_labels(points: np.ndarray, labels: np.ndarray, source: np.ndarray,
                     k: int) -> tuple[np.ndarray, np.ndarray]:
    """Give every non-annotated point (``source == NONE``) the K-NN majority label of the annotated ones.

    Returns new ``labels`` and ``source`` (propagated points flagged PROPAGATED); unchanged without annotations.
    """
    annotated = source == ANNOTATED
    todo = source == NONE
    if not annotated.any() or not todo.any():
        return labels, source
    labels, source = labels.copy(), source.copy()
    labels[todo] = knn_majority(points[annotated], labels[annotated], points[todo], k)
    source[todo] = PROPAGATED
    return labels, source
