# The permeability tensor of a scanned sample: data/pack64.tif, a periodic pack of
# overlapping spheres (porosity about 0.39) written as an 8-bit scan (blur and noise;
# python -m porosph.analysis.samples pack examples/data/pack64.tif --grey). 64^3 voxels of
# 10 um, one particle per voxel, one steady solve per axis.
#   porosph inspect examples/ct_tensor.yaml        # porosity, percolation, memory, pictures
#   porosph run examples/ct_tensor.yaml --out runs/ct_tensor
dimension: 3
geometry:
  type: ct
  path: data/pack64.tif          # relative to this file
  voxel_size: 1.0e-5             # m: the scanner's voxel edge (no default)
  threshold: 128                 # grey value; or otsu
  solid: above                   # grey >= threshold is solid
  voxels_per_particle: 1
fluid:
  density: 1000.0
  dynamic_viscosity: 1.0e-3
  body_force: [1.0, 0.0, 0.0]    # direction; the magnitude follows from reynolds
  reynolds: 0.01
run:
  stop: steady
  directions: [x, y, z]          # the whole tensor
