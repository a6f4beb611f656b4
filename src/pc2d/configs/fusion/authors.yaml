# The authors' released inference config (docs/paper-fidelity.md, "Fusion"): 400 car, 100 top, 100 bottom, 400 conic.
counts: {car: 400, conic: 400, top: 100, bottom: 100}
placement: {width: 1024, height: 512}
occlusion: mesh
