dimension: 3
geometry: {type: lattice, lattice: bcc, porosity: 0.6, cell_size: 1.0e-3}
resolution: 32
fluid: {body_force: [1.0, 0.0, 0.0], reynolds: 0.01}
