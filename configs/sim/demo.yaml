# The CPU demo: a SemanticKITTI-format target (train 00, 01; test 08; 80 scans each), a nuScenes-format
# source (4 mini-train scenes + scene-0103 of the official val split = the paper split's test; 81 sweeps,
# 9 key frames each) and a SynLiDAR-format source (00, 01, 02), each written in under a minute on 2 cores.
semantickitti:
  sequences: ["00", "01", "08"]
  num_scans: 80
  lidar: {azimuth_steps: 1024}
  camera: {scale: 0.5}
nuscenes:
  sequences: ["scene-0061", "scene-0553", "scene-0655", "scene-0757", "scene-0103"]
  num_scans: 81
  lidar: {azimuth_steps: 1080}
  camera: {scale: 0.4}
synlidar:
  sequences: ["00", "01", "02"]
  num_scans: 80
  lidar: {azimuth_steps: 1200}
