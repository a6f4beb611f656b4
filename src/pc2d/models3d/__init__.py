"""3D MinkUNet on spconv: voxelisation, augmentation, training, inference."""
