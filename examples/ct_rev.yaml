# Representative elementary volume of a scanned sample: k of the whole image, of a nested
# central sub-volume, and of eight tiles of half the edge. Each sub-volume is mirrored along
# its flow axis (a crop is not periodic), the force along x. The rev report plots k against
# the sub-volume edge with the tiles' spread as an error bar and writes rev.md.
#   porosph study examples/ct_rev.yaml --out runs/ct_rev
name: ct_rev
base: ct_tensor.yaml
sweep:
  product:
    geometry.mirror: [flow]
    run.directions: [null]
  zip:
    geometry.crop:
      - [[0, 64], [0, 64], [0, 64]]          # the whole image
      - [[8, 56], [8, 56], [8, 56]]          # nested, 48^3
      - [[0, 32], [0, 32], [0, 32]]          # eight tiles, 32^3
      - [[0, 32], [0, 32], [32, 64]]
      - [[0, 32], [32, 64], [0, 32]]
      - [[0, 32], [32, 64], [32, 64]]
      - [[32, 64], [0, 32], [0, 32]]
      - [[32, 64], [0, 32], [32, 64]]
      - [[32, 64], [32, 64], [0, 32]]
      - [[32, 64], [32, 64], [32, 64]]
case_name: "{geometry.crop}"
reference: none
report:
  - {type: rev}
