# The paper's settings (§4.2, official-facts §2): 60 scans per scene, no extension, crop and equalisation
# defaults of the authors' release, K=5 label propagation on nuScenes, normals on every point.
scans_per_scene: 60
extension: 0
extension_step: 2
equalise: true
normals_knn: 30
normals_voxel: 0.0
propagate_k: 5
