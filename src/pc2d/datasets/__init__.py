"""Readers and writers of native LiDAR dataset formats (SemanticKITTI, nuScenes, SynLiDAR)."""
