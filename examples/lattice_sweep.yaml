# The seed poster's sweep, small: SC, BCC and FCC sphere lattices at four porosities,
# 16^3 particles per cell, body force from a target Reynolds number (creeping flow).
#   porosph study examples/lattice_sweep.yaml --out runs/lattice_sweep
name: lattice_sweep
base:
  dimension: 3
  geometry: {type: lattice, lattice: sc, cell_size: 1.0e-3, porosity: 0.6}
  resolution: 16
  fluid:
    density: 1000.0
    dynamic_viscosity: 1.0e-3
    body_force: [0.0, 0.0, 1.0]      # direction; the magnitude follows from reynolds
    reynolds: 0.01
  kernel: wendland_c2
  boundary: mirror                 # the flow continued through the wall (fixed-particle modes)
  run: {stop: steady, tolerance: 1.0e-4}
sweep:
  product:
    geometry.lattice: [sc, bcc, fcc]
    geometry.porosity: [0.55, 0.657, 0.784, 0.875]   # SC: Zick & Homsy c = 0.45 ... 0.125
case_name: "{geometry.lattice}-phi{geometry.porosity}"
reference: auto
report:
  - {type: permeability_vs_porosity, group: geometry.lattice}
  - {type: error_vs_wall_time, group: geometry.lattice}
  - {type: convergence}
