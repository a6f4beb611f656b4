# The paper's settings (§4.2; docs/paper-fidelity.md, "Data and scenes"): 60 scans per scene, no extension, crop and equalisation
# defaults of the authors' release, K=5 label propagation on nuScenes. The paper's normals come from NKSR
# meshes; here Open3D estimates them on 2 cm voxels (on every point, normals_voxel: 0, the neighbour search
# needs about 0.7 kB per point: 7 GB for a 10M-point scene).
scans_per_scene: 60
extension: 0
extension_step: 2
equalise: true
normals_knn: 30
normals_voxel: 0.02
propagate_k: 5
# The views' reference height above the ground: nuScenes' LIDAR_TOP 1.84 m, SemanticKITTI's 1.73 m.
record_sensor_height: true
