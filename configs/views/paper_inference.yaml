# The paper's inference setting (§4.2): 250 views per pose family = 1000 per scene and modality.
counts: {car: 250, conic: 250, top: 250, bottom: 250}
top_altitude: 15.0
bottom_altitude: 15.0
