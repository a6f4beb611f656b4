# Tests: 64x32 images, one view per family.
width: 64
height: 32
counts: {car: 1, conic: 1, top: 1, bottom: 1}
