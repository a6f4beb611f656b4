"""PC2D datasets: rendered views of labelled scenes as 2D segmentation datasets (on the fly or exported)."""
