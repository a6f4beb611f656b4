"""nuScenes label propagation: key-frame ground truth to every sweep point by a K-NN majority vote."""

from __future__ import annotations

import numpy as np

NONE, ANNOTATED, PROPAGATED = 0, 1, 2


def knn_majority(sources: np.ndarray, source_labels: np.ndarray, queries: np.ndarray, k: int = 5) -> np.ndarray:
    """Label each query point with the majority label of its ``k`` nearest source points (pykdtree).

    Ties go to the tied label of the nearest neighbour (each vote counts 2, the nearest one gets +1).
    """
    from pykdtree.kdtree import KDTree

    k = min(k, len(sources))
    values, compact = np.unique(np.asarray(source_labels), return_inverse=True)
    tree = KDTree(np.ascontiguousarray(sources, dtype=np.float32))
    _, nn = tree.query(np.ascontiguousarray(queries, dtype=np.float32), k=k)
    nn = nn.reshape(len(queries), k).astype(np.int64)
    lab = compact.ravel()[nn]  # (M, k) compact labels
    u = len(values)
    rows = np.repeat(np.arange(len(queries), dtype=np.int64), k) * u
    votes = 2 * np.bincount(rows + lab.ravel(), minlength=len(queries) * u).reshape(len(queries), u)
    votes[np.arange(len(queries)), lab[:, 0]] += 1
    return values[votes.argmax(axis=1)]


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
