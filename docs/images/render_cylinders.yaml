dimension: 2
geometry: {type: cylinders, arrangement: square, solid_fraction: 0.3, cell_size: 1.0e-3}
resolution: 50
fluid: {body_force: [1.0, 0.0], reynolds: 0.01}
