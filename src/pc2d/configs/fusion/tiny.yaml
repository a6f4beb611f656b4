# Tests: a handful of small views (their size: the 2D ensemble's, pc2d/tiny).
counts: {car: 4, conic: 4, top: 1, bottom: 1}
batch_size: 4
occlusion: zbuffer
