# Square SS aluminium panel with self-sensing PZT5A layers top and bottom (paper section IV.B).
# Total thickness 0.05 in; PZT5A 0.01 in each side (paper), aluminium core 0.03 in.
panel:
  a: 0.305              # m (12 in), paper
  b: 0.305              # m (12 in), paper
  boundary: simply-supported
  layers:               # bottom -> top; voltage signs default to -1 (bottom) / +1 (top)
    - {material: pzt5a, thickness: 0.254e-3}     # 0.01 in, paper
    - {material: aluminum, thickness: 0.762e-3}  # 0.03 in
    - {material: pzt5a, thickness: 0.254e-3}     # 0.01 in, paper
mesh: {nx: 10, ny: 10}  # paper: 10x10 mesh
modes:
  count: 16             # paper: 16 modes, (1,1) ... (4,4)
  mn_max: [4, 4]
aero:
  yaw_deg: 0.0
  lambda: 0.0
  ca: 0.01              # paper
damping: {modal_zeta: 0.01}   # paper: 1 % modal damping for all modes
piezo:
  patches: all-cells
  v_max: 152.0          # V, paper (E_max 600 kV/m x 0.254 mm = 152.4 V)
