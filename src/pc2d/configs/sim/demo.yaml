# The CPU demo: a SemanticKITTI-format target (train 00, 01; test 08; 80 scans each), a nuScenes-format
# source (4 mini-train scenes + scene-0103 of the official val split = the paper split's test; 81 sweeps,
# 9 key frames each) and a SynLiDAR-format source (00, 01, 02), each written in under a minute on 2 cores.
semantickitti:
  sequences: ["00", "01", "10", "08"]
  num_scans: 80
  lidar: {azimuth_steps: 1024}
  camera: {scale: 0.5, every: 2}
  style:
    floor_parked: {car: 6, truck: 6, other_vehicle: 6, motorcycle: 16, bicycle: 16, pedestrian: 10}
    floor_passing: {car: 4, truck: 4, other_vehicle: 4, bicyclist: 18, motorcyclist: 16, pedestrian: 6}
nuscenes:
  sequences: ["scene-0061", "scene-0553", "scene-0655", "scene-0757", "scene-0103"]
  num_scans: 81
  keyframe_every: 5  # key frames at 4 Hz (nuScenes: 2 Hz) so that the short demo scenes label every class
  lidar: {azimuth_steps: 1080}
  camera: {scale: 0.4}
  style:
    floor_parked: {car: 6, truck: 4, bus: 4, other_vehicle: 4, motorcycle: 16, bicycle: 18, pedestrian: 12,
                   barrier: 8, traffic_cone: 16}
    floor_passing: {car: 4, truck: 6, bus: 6, other_vehicle: 6, bicyclist: 10, motorcyclist: 10, pedestrian: 6}
synlidar:
  sequences: ["00", "01", "02"]
  num_scans: 80
  lidar: {azimuth_steps: 1200}
