# Tests: a handful of small views.
counts: {car: 4, conic: 4, top: 1, bottom: 1}
placement: {width: 128, height: 64}
batch_size: 4
occlusion: zbuffer
