# CPU demo: 60 views per scene at 512x256 (the demo's 2D models are trained at that size).
counts: {car: 24, conic: 24, top: 6, bottom: 6}
placement: {width: 512, height: 256}
batch_size: 6
occlusion: mesh
