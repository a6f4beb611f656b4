# Tiny datasets for tests: one short sequence per format, coarse azimuth steps and small images (seconds).
semantickitti:
  sequences: ["00"]
  num_scans: 12
  lidar: {azimuth_steps: 512}
  camera: {scale: 0.25}
nuscenes:
  sequences: ["scene-0757"]
  num_scans: 21  # key frames at sweeps 0, 10, 20
  lidar: {azimuth_steps: 360}
  camera: {scale: 0.15}
synlidar:
  sequences: ["00"]
  num_scans: 12
  lidar: {azimuth_steps: 512}
