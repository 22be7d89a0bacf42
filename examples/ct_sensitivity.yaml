# How much the permeability of a scanned sample depends on the choices made before the
# solve: the threshold (grey 118, 128, 138 and Otsu's), the particle spacing (1 and 2
# voxels) and the faces (plain periodic, or mirrored along the flow axis). Force along x.
#   porosph study examples/ct_sensitivity.yaml --out runs/ct_sensitivity
name: ct_sensitivity
base: ct_tensor.yaml
sweep:
  product:
    geometry.threshold: [118, 128, 138, otsu]
    geometry.voxels_per_particle: [1, 2]
    geometry.mirror: [null, flow]
    run.directions: [null]
case_name: "t{geometry.threshold}-vpp{geometry.voxels_per_particle}-{geometry.mirror}"
reference: none
report:
  - {type: permeability_vs_key, key: geometry.threshold, group: "geometry.voxels_per_particle, geometry.mirror"}
