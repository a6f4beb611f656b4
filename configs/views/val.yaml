# Authors' validation views: 20/5/5/20 per scene (car/top/bottom/conic).
counts: {car: 20, conic: 20, top: 5, bottom: 5}
