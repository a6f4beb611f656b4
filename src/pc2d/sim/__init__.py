"""Synthetic driving world: procedural streets, LiDAR and camera simulation, writers of the native formats."""
