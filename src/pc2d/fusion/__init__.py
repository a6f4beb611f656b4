"""Multi-view pseudo-labels: back-projection of 2D scores, occlusion test, voting, pseudo-label writing.

``pseudo_label_scene(scene, ensemble, cfg, device) -> FusionResult`` labels one prepared scene;
``pc2d pseudo-label`` runs it over a folder of scenes and writes the files described in ``pc2d.fusion.outputs``.
"""

from pc2d.lazy import lazy_exports

_EXPORTS = {"FusionConfig": "config", "FusionResult": "voting", "OracleMember": "predictors",
            "pseudo_label_scene": "pseudo_label"}
__all__ = sorted(_EXPORTS)
__getattr__ = lazy_exports(__name__, _EXPORTS)
