"""Synthetic driving world: procedural streets, LiDAR and camera simulation, writers of the native formats.

``pc2d simulate --format {semantickitti,nuscenes,synlidar} --out DIR [--preset tiny|demo] [--seed N]
[--sequences K] [--scans N] [--lidar MODEL] [key=value ...]`` or ``simulate(load_sim_config(fmt, preset), out)``.

How a dataset is made (one independent street per sequence / scene, from ``(seed, sequence index)``):

- ``world``: a centre line of straight pieces and arcs over gentle hills; its cross-section (lanes with markings
  and zebra crossings, parking lanes, curbs, sidewalks, bumpy verges and yards); cross streets; lots with
  buildings (L-shapes, windows), fences, walls, hedges, trees, bushes; street lights, traffic signs on poles,
  bins and benches, barriers and cones; parked vehicles and two-wheelers, standing pedestrians; movers (cars,
  trucks, buses, other vehicles, bicyclists, motorcyclists in their lanes, pedestrians on the sidewalks).
  Triangles carry a world class (``classes.WORLD_CLASSES``), an instance id, a reflectivity and a colour.
- ``sensors``: Open3D ``RaycastingScene`` for the static world (built once) and the movers (posed per scan);
  the nearer hit wins. LiDAR models in ``configs/sim/lidar/`` (``hdl64``, ``hdl32``, ``synlidar``): beams, FOV,
  azimuth steps, rate, mount, range limits, range noise, random / far / grazing dropout, intensity =
  reflectivity ** gamma * cos(incidence) ** k / (1 + (range / falloff) ** 2) (+ noise) scaled to [0, 1] or
  0..255. A pinhole camera is ray cast per pixel and shaded (sun + sky + fog); its mask holds raw ids.
- ``classes.raw_ids``: lookup arrays world class -> raw ids of each format, with SemanticKITTI's moving-*
  ids (252..259) for movers.

What is written (through ``pc2d.datasets`` writers):

- SemanticKITTI: ``sequences/XX/{velodyne,labels,image_2,image_2_labels}``, ``poses.txt`` (left-camera frame,
  first pose = identity), ``calib.txt`` (P0..P3 and Tr; inv(Tr) @ P @ Tr gives the LiDAR poses), ``times.txt``.
  Instance ids go in the label's upper 16 bits.
- nuScenes v1.0-mini: all tables plus lidarseg on key frames (every ``keyframe_every``-th sweep at 20 Hz),
  LIDAR_TOP points (x, y, z, intensity 0..255, ring) in the nuScenes LiDAR frame (x right, y forward),
  camera images on key frames (``camera.channels``: CAM_FRONT, or up to all six at their nuScenes yaws) with
  masks in ``pc2d_camera_masks/``. Scene names are real nuScenes names
  (the demo's scene-0103 belongs to the official val split = the paper split's test set).
- SynLiDAR: SemanticKITTI files with SynLiDAR ids, LiDAR-frame poses, no calib and no camera.
- ``pc2d_simulation.json`` at the root: the full config that made the dataset.

The domains differ in sensor and scene style (``configs/sim/{semantickitti,nuscenes,synlidar}.yaml``; every
knob is in ``config.StyleConfig`` / ``LidarConfig``). The demo's SemanticKITTI sequences 00, 01 fall in the
paper's train split and 08 is its test sequence.
"""
