# SynLiDAR-like domain: dense noise-free 64-beam LiDAR, no camera, a mixed synthetic town
# (medium roads, mixed buildings, regular tree rows, generic object sizes).
lidar_model: synlidar
sequences: ["00", "01", "02"]
camera:
  enabled: false
style:
  road_width: [7.0, 10.0]
  lanes: [2, 2]
  parking_lane_prob: 0.5
  sidewalk_width: [2.0, 3.0]
  verge_width: [1.0, 2.5]
  soil_prob: 0.5
  lot_width: [15.0, 30.0]
  building_prob: 0.8
  setback: [2.0, 8.0]
  building_depth: [10.0, 20.0]
  building_height: [6.0, 20.0]
  fence_prob: 0.2
  wall_prob: 0.2
  hedge_prob: 0.1
  tree_spacing: 10.0
  yard_trees: 0.5
  bushes: 1.0
  light_spacing: 30.0
  sign_spacing: 30.0
  intersection_spacing: 100.0
  curve_prob: 0.3
  hill_amplitude: 0.6
  terrain_roughness: 0.08
  parked_per_100m: 10.0
  driveway_cars: 0.2
  parked_mix: {car: 0.7, truck: 0.1, other_vehicle: 0.05, motorcycle: 0.08, bicycle: 0.07}
  moving_per_100m: 4.0
  moving_mix: {car: 0.6, truck: 0.1, bus: 0.05, other_vehicle: 0.05, bicyclist: 0.12, motorcyclist: 0.08}
  pedestrians_per_100m: 3.0
  standing_per_100m: 1.5
  furniture_per_100m: 2.0
  barriers_per_100m: 0.5
  object_scale: [0.85, 1.2]
  ego_speed: [6.0, 10.0]
