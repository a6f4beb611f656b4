# SemanticKITTI-like domain: HDL-64 LiDAR, KITTI image_2 camera, suburban Karlsruhe-style streets
# (narrow two-lane roads, front yards, many trees, hedges and fences, mostly parked cars).
lidar_model: hdl64
sequences: ["00", "01", "08"]
camera:
  enabled: true
  width: 1241
  height: 376
  focal: 718.856
  every: 1
  mount_forward: 0.27
  mount_height: 1.65
  # a photo's look (pc2d.sim.photo): without it a colourised point renders as the photo looked, and the
  # rare-class experiment has no camera-to-render gap to bridge
  appearance: {texture: 0.35, texture_scale: 0.15, exposure: 0.35, white_balance: 0.06, vignetting: 0.3,
               blur: 1.2, shot_noise: 0.6}
style:
  road_width: [6.0, 8.0]
  lanes: [2, 2]
  parking_lane_prob: 0.35
  sidewalk_width: [1.5, 2.5]
  verge_width: [1.0, 4.0]
  soil_prob: 0.3
  lot_width: [12.0, 25.0]
  building_prob: 0.7
  setback: [4.0, 12.0]
  building_depth: [8.0, 16.0]
  building_height: [4.0, 10.0]
  fence_prob: 0.2
  wall_prob: 0.1
  hedge_prob: 0.5
  tree_spacing: 5.0
  yard_trees: 3.0
  bushes: 5.0
  light_spacing: 35.0
  sign_spacing: 6.0
  intersection_spacing: 120.0
  curve_prob: 0.4
  hill_amplitude: 1.0
  terrain_roughness: 0.12
  parked_per_100m: 8.0
  driveway_cars: 0.4
  parked_mix: {car: 0.85, truck: 0.04, other_vehicle: 0.02, motorcycle: 0.04, bicycle: 0.05}
  moving_per_100m: 3.0
  moving_mix: {car: 0.72, truck: 0.06, bus: 0.02, other_vehicle: 0.02, bicyclist: 0.12, motorcyclist: 0.06}
  pedestrians_per_100m: 1.0
  standing_per_100m: 0.5
  furniture_per_100m: 1.0
  barriers_per_100m: 0.0
  object_scale: [0.9, 1.05]
  ego_speed: [7.0, 11.0]
