# Velodyne HDL-32E as in nuScenes: 32 beams over +10..-30 deg, 20 Hz, ~1080 azimuth steps, mounted 1.84 m
# high and 0.94 m ahead of the ego origin, integer intensity 0..255 with a steep response curve.
model: hdl32
beams: 32
fov_up_deg: 10.0
fov_down_deg: -30.0
azimuth_steps: 1080
rate_hz: 20.0
mount_height: 1.84
mount_forward: 0.94
min_range: 1.0
max_range: 70.0
range_noise: 0.03
dropout: 0.05
far_dropout: 0.35
grazing_dropout: 0.6
intensity_scale: 255.0
intensity_gamma: 1.6
incidence_exp: 1.2
range_falloff: 30.0
intensity_noise: 0.02
beam_gain_spread: 0.08
