"""Z-buffer point renderer in torch (CPU or CUDA), modality images, label images, depth maps."""
