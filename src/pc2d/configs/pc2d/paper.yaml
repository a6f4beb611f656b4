# The paper's PC2D datasets (§4.2): 1024x512, point size 2 for image and label, the authors' generation
# counts 80/20/20/80 (car/top/bottom/conic) per training scene and 20/5/5/20 per validation scene, and
# 400k on-the-fly training samples drawn uniformly over the training scenes.
views:
  width: 1024
  height: 512
  hfov_deg: 90.0
  counts: {car: 80, conic: 80, top: 20, bottom: 20}
  top_altitude: 10.0
  bottom_altitude: 10.0
val_counts: {car: 20, conic: 20, top: 5, bottom: 5}
length: 400000
render:
  image_point_size: 2
  label_point_size: 2
