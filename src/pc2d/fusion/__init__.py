"""Multi-view pseudo-labels: back-projection of 2D scores, occlusion test, voting, pseudo-label writing."""
