# Tests: seconds on the synthetic world's tiny datasets.
scans_per_scene: 4
normals_knn: 10
normals_voxel: 0.1
colour_frame_margin: 2
