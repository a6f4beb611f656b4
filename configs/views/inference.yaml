# Authors' inference config: 400/100/100/400 views per scene and model (car/top/bottom/conic) = 1000,
# extra altitude up to 15 m for top and bottom views.
counts: {car: 400, conic: 400, top: 100, bottom: 100}
top_altitude: 15.0
bottom_altitude: 15.0
