"""Multi-view pseudo-labels: back-projection of 2D scores, occlusion test, voting, pseudo-label writing.

``pseudo_label_scene(scene, ensemble, cfg, device) -> FusionResult`` labels one prepared scene;
``pc2d pseudo-label`` runs it over a folder of scenes and writes the files described in ``pc2d.fusion.outputs``.
"""

from pc2d.fusion.config import FusionConfig
from pc2d.fusion.predictors import OracleMember
from pc2d.fusion.pseudo_label import pseudo_label_scene
from pc2d.fusion.voting import FusionResult

__all__ = ["FusionConfig", "FusionResult", "OracleMember", "pseudo_label_scene"]
