# The authors' other label variant: label points drawn 6 px wide (image points stay 2 px).
image_point_size: 2
label_point_size: 6
