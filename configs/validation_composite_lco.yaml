# Fig. 1b LCO validation (paper): SS graphite/epoxy [0/45/-45/90]s square, 12 x 12 x 0.048 in,
# 12x12 MIN3 mesh, the six x-modes (1,1) ... (6,1), c_a = 0.1, zero yaw (same case as composite_square.yaml).
panel:
  a: 0.305              # m (12 in), paper
  b: 0.305              # m (12 in), paper
  boundary: simply-supported
  layers:               # bottom -> top, [0/45/-45/90]s, paper; 8 x 0.15 mm = 1.2 mm (0.048 in)
    - {material: graphite_epoxy, thickness: 0.15e-3, angle_deg: 0}
    - {material: graphite_epoxy, thickness: 0.15e-3, angle_deg: 45}
    - {material: graphite_epoxy, thickness: 0.15e-3, angle_deg: -45}
    - {material: graphite_epoxy, thickness: 0.15e-3, angle_deg: 90}
    - {material: graphite_epoxy, thickness: 0.15e-3, angle_deg: 90}
    - {material: graphite_epoxy, thickness: 0.15e-3, angle_deg: -45}
    - {material: graphite_epoxy, thickness: 0.15e-3, angle_deg: 45}
    - {material: graphite_epoxy, thickness: 0.15e-3, angle_deg: 0}
mesh: {nx: 12, ny: 12}  # paper: 12x12 MIN3 mesh
modes:
  count: 6              # paper: six modes in the x direction, (1,1) ... (6,1)
  mn_max: [6, 1]
aero:
  yaw_deg: 0.0
  lambda: 0.0
  ca: 0.1               # paper, Fig. 1 validation
damping: {modal_zeta: 0.0}
