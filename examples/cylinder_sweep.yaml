# Square cylinder arrays against Sangani & Acrivos (1982): solid fraction x resolution.
#   porosph study examples/cylinder_sweep.yaml --out runs/cylinder_sweep
name: cylinder_sweep
base:
  dimension: 2
  geometry: {type: cylinders, arrangement: square, cell_size: 0.1, solid_fraction: 0.1}
  resolution: 25
  fluid: {body_force: [1.0, 0.0], reynolds: 0.01}
  kernel: wendland_c2
  boundary: mirror                 # the flow continued through the wall (fixed-particle modes)
  run: {stop: steady, tolerance: 1.0e-5}
sweep:
  product:
    geometry.solid_fraction: [0.1, 0.2, 0.3, 0.4]
    resolution: [25, 50]
case_name: "c{geometry.solid_fraction}-n{resolution}"
report:
  - {type: error_vs_wall_time, group: resolution}
  - {type: convergence}
