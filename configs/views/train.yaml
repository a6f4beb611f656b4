# Authors' PC2D generation config: 80/20/20/80 views per scene (car/top/bottom/conic), yaw 30, roll 180,
# extra altitude 10 m, offset 1 m (conic: none).
counts: {car: 80, conic: 80, top: 20, bottom: 20}
car_yaw_deg: 30.0
top_roll_deg: 180.0
bottom_roll_deg: 180.0
top_altitude: 10.0
bottom_altitude: 10.0
car_offset: 1.0
top_offset: 1.0
bottom_offset: 1.0
