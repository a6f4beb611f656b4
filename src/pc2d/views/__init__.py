"""Virtual cameras: pinhole model and the four pose families (car, conic, top, bottom)."""
