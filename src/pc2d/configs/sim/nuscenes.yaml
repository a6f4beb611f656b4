# nuScenes-like domain: HDL-32 LiDAR at 20 Hz (key frames every 10th sweep = 2 Hz), CAM_FRONT on key frames
# (camera.channels: up to all six, each at its nuScenes yaw, six times the camera time),
# dense downtown streets (wide multi-lane roads, tall buildings close to the sidewalk, buses, trucks, crowds of
# pedestrians, road works with barriers and cones), with the street trees, planted verges and small front
# yards of Boston and Singapore (vegetation and terrain are among nuScenes' largest classes).
lidar_model: hdl32
sequences: ["scene-0061", "scene-0553", "scene-0655", "scene-0757", "scene-0103"]
keyframe_every: 10
location: boston-seaport
camera:
  enabled: true
  width: 1600
  height: 900
  focal: 1266.0
  every: 10
  mount_forward: 1.70
  mount_height: 1.51
  channels: [CAM_FRONT]
  # a photo's look (pc2d.sim.photo): without it a colourised point renders as the photo looked, and the
  # rare-class experiment has no camera-to-render gap to bridge
  appearance: {texture: 0.35, texture_scale: 0.15, exposure: 0.35, white_balance: 0.06, vignetting: 0.3,
               blur: 1.2, shot_noise: 0.6}
style:
  road_width: [10.0, 14.0]
  lanes: [2, 4]
  parking_lane_prob: 0.6
  sidewalk_width: [2.5, 4.5]
  verge_width: [1.0, 2.5]
  soil_prob: 0.2
  lot_width: [15.0, 35.0]
  building_prob: 0.95
  setback: [0.0, 5.0]
  building_depth: [12.0, 25.0]
  building_height: [10.0, 30.0]
  fence_prob: 0.05
  wall_prob: 0.2
  hedge_prob: 0.15
  tree_spacing: 15.0
  yard_trees: 0.5
  bushes: 1.0
  light_spacing: 25.0
  sign_spacing: 25.0
  intersection_spacing: 80.0
  curve_prob: 0.2
  hill_amplitude: 0.4
  terrain_roughness: 0.05
  parked_per_100m: 12.0
  driveway_cars: 0.0
  parked_mix: {car: 0.72, truck: 0.12, other_vehicle: 0.06, motorcycle: 0.06, bicycle: 0.04}
  moving_per_100m: 4.0
  moving_mix: {car: 0.66, truck: 0.10, bus: 0.06, other_vehicle: 0.05, bicyclist: 0.08, motorcyclist: 0.05}
  pedestrians_per_100m: 6.0
  standing_per_100m: 3.0
  furniture_per_100m: 3.0
  barriers_per_100m: 2.0
  object_scale: [1.0, 1.15]
  ego_speed: [4.0, 8.0]
