# The CPU demo: a SemanticKITTI-format target (train 00, 01; test 08; 80 scans each), a nuScenes-format
# source (4 mini-train scenes + scene-0103 of the official val split = the paper split's test; 81 sweeps,
# 9 key frames each) and a SynLiDAR-format source (00, 01, 02), each written in under a minute on 2 cores.
semantickitti:
  sequences: ["00", "01", "10", "08"]
  num_scans: 80
  lidar: {azimuth_steps: 1024}
  camera: {scale: 0.5, every: 2}
  style:
    # Large vehicles mostly parked: a vehicle that passes close to the sensor leaves a long trail of moving-*
    # points in the registered scene (with 4 of 10 floor trucks passing, 70-92 % of the target truck points
    # were trails; real SemanticKITTI has few moving points).
    floor_parked: {car: 8, truck: 11, other_vehicle: 11, motorcycle: 16, bicycle: 16, pedestrian: 10}
    floor_passing: {car: 2, truck: 1, other_vehicle: 1, bicyclist: 18, motorcyclist: 16, pedestrian: 6}
    parking_lane_prob: 1.0  # both sides: room for the parked floors (a vehicle that finds no slot passes by)
nuscenes:
  sequences: ["scene-0061", "scene-0553", "scene-0655", "scene-0757", "scene-0103"]
  num_scans: 81
  keyframe_every: 5  # key frames at 4 Hz (nuScenes: 2 Hz) so that the short demo scenes label every class
  lidar: {azimuth_steps: 1080}
  camera: {scale: 0.4}
  style:
    # Cars are the common vehicle and trucks outnumber buses and other vehicles, as in nuScenes (car 4 %, truck
    # 1.4 %, bus 0.4 % of its points). A 4-s scene is a 30 m stretch: the floors of one scene are a third of
    # those of an 80-scan target sequence, and the source meets the 10-instance floor over its five scenes (with
    # ten floor buses and trucks per scene they took 20-45 % of every scene's points, cars 1-15 %, and the 2D
    # models called every large vehicle other-vehicle).
    floor_parked: {car: 10, truck: 1, bus: 0, other_vehicle: 1, motorcycle: 6, bicycle: 6, pedestrian: 6,
                   barrier: 4, traffic_cone: 6}
    floor_passing: {car: 4, truck: 2, bus: 1, other_vehicle: 1, bicyclist: 4, motorcyclist: 4, pedestrian: 4}
    parked_per_100m: 5.0
    parked_mix: {car: 0.82, truck: 0.06, other_vehicle: 0.02, motorcycle: 0.06, bicycle: 0.04}
    moving_mix: {car: 0.72, truck: 0.10, bus: 0.02, other_vehicle: 0.03, bicyclist: 0.08, motorcyclist: 0.05}
    # Vegetation and terrain as common as in nuScenes (15 % and 7 % of its points; here they were 1-9 % and
    # 0.5-3 %), and in the target's forms (hedges, bushes, yards): with the downtown defaults the 2D models
    # called target hedges and bushes cars or trucks and target lawns road.
    hedge_prob: 0.35
    bushes: 3.0
    yard_trees: 1.5
    tree_spacing: 10.0
    setback: [2.0, 8.0]
    verge_width: [1.5, 4.0]
    building_prob: 0.85
synlidar:
  sequences: ["00", "01", "02"]
  num_scans: 80
  lidar: {azimuth_steps: 1200}
