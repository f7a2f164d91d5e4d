# Rectangular SS graphite/epoxy [0/45/-45/90]s panel, 38.1 x 30.5 x 0.12 cm (paper section IV.D).
# Material: Table 1 (built-in "graphite_epoxy"). 8 plies x 0.15 mm = 1.2 mm (0.048 in).
panel:
  a: 0.381              # m (15 in), paper
  b: 0.305              # m (12 in), paper
  boundary: simply-supported
  layers:               # bottom -> top, [0/45/-45/90]s, paper
    - {material: graphite_epoxy, thickness: 0.15e-3, angle_deg: 0}
    - {material: graphite_epoxy, thickness: 0.15e-3, angle_deg: 45}
    - {material: graphite_epoxy, thickness: 0.15e-3, angle_deg: -45}
    - {material: graphite_epoxy, thickness: 0.15e-3, angle_deg: 90}
    - {material: graphite_epoxy, thickness: 0.15e-3, angle_deg: 90}
    - {material: graphite_epoxy, thickness: 0.15e-3, angle_deg: -45}
    - {material: graphite_epoxy, thickness: 0.15e-3, angle_deg: 45}
    - {material: graphite_epoxy, thickness: 0.15e-3, angle_deg: 0}
mesh: {nx: 12, ny: 12}
modes: {count: 16}      # paper: lowest 16 modes
aero:
  yaw_deg: 0.0
  lambda: 0.0
  ca: 0.01              # paper
damping: {modal_zeta: 0.0}
