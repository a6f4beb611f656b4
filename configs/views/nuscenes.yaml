# nuScenes LIDAR_TOP sits about 1.84 m above the ground (SemanticKITTI's HDL-64: 1.73 m, the default).
# The heading comes from the trajectory (the nuScenes LiDAR frame has y forward).
sensor_height: 1.84
heading_axis: auto
