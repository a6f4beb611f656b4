# The CPU demo: the paper's 60-scan scenes with normals on 5 cm voxels.
scans_per_scene: 60
normals_knn: 20
normals_voxel: 0.05
