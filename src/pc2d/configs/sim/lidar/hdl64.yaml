# Velodyne HDL-64E as in SemanticKITTI: 64 beams over +2..-24.8 deg, 10 Hz, mounted 1.73 m high,
# remission in [0, 1] with a soft response curve.
model: hdl64
beams: 64
fov_up_deg: 2.0
fov_down_deg: -24.8
azimuth_steps: 2048
rate_hz: 10.0
mount_height: 1.73
mount_forward: 0.0
min_range: 2.0
max_range: 100.0
range_noise: 0.02
dropout: 0.02
far_dropout: 0.25
grazing_dropout: 0.4
intensity_scale: 1.0
intensity_gamma: 0.8
incidence_exp: 0.6
range_falloff: 90.0
intensity_noise: 0.03
beam_gain_spread: 0.15
