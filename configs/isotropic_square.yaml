# Square simply supported aluminium panel, 12 x 12 x 0.05 in (paper: 30.5 x 30.5 x 0.13 cm).
# Paper: Fig. 1a validation and Figs. 3-4 (LCO with yaw). Material: Table 1 (built-in "aluminum").
panel:
  a: 0.305              # m (12 in), paper
  b: 0.305              # m (12 in), paper
  boundary: simply-supported   # immovable in-plane edges, paper
  layers:
    - {material: aluminum, thickness: 1.27e-3}   # 0.05 in (the paper rounds to 0.13 cm)
mesh: {nx: 12, ny: 12}  # paper: 12x12 MIN3 mesh (288 triangles)
modes: {count: 16, mn_max: [4, 4]}   # paper: the 16 modes (1,1)..(4,4)
aero:
  yaw_deg: 0.0
  lambda: 0.0
  ca: 0.01              # paper (section IV; Fig. 1a itself uses 0.1)
damping: {modal_zeta: 0.0}   # paper: structural damping neglected
