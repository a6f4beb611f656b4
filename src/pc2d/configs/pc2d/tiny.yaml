# Tests: small images, a handful of views per scene.
views:
  width: 64
  height: 32
  counts: {car: 2, conic: 2, top: 1, bottom: 1}
val_counts: {car: 1, conic: 1, top: 1, bottom: 1}
render:
  image_point_size: 2
  label_point_size: 2
