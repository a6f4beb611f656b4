# Authors' point sizes (2 px image, 2 px label), pyrender's far plane, depth images capped at 50 m,
# empty label pixels trained as background (class 0).
image_point_size: 2
label_point_size: 2
near: 0.1
far: 100.0
depth_max: 50.0
normals_frame: world
empty_label: background
