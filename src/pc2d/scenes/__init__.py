"""Scene preparation: registration of scans into dense scenes, cropping, intensity equalisation, normals."""
