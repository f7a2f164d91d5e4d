# Fig. 1a LCO validation (paper): SS aluminium square 12 x 12 x 0.05 in (30.5 x 30.5 x 0.13 cm),
# 12x12 MIN3 mesh, the six x-modes (1,1) ... (6,1), c_a = 0.1, zero yaw.
# Same panel as isotropic_square.yaml; only the modes and c_a differ.
panel:
  a: 0.305              # m (12 in), paper
  b: 0.305              # m (12 in), paper
  boundary: simply-supported   # immovable in-plane edges, paper
  layers:
    - {material: aluminum, thickness: 1.27e-3}   # 0.05 in (the paper rounds to 0.13 cm)
mesh: {nx: 12, ny: 12}  # paper: 12x12 MIN3 mesh (288 triangles)
modes:
  count: 6              # paper, Fig. 1a: six modes in the x direction, (1,1) ... (6,1)
  mn_max: [6, 1]
aero:
  yaw_deg: 0.0
  lambda: 0.0
  ca: 0.1               # paper, Fig. 1 validation
damping: {modal_zeta: 0.0}   # paper: structural damping neglected
