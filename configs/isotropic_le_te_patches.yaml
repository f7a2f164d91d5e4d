# Square SS aluminium panel 12 x 12 x 0.05 in with PZT5A embedded only in the yaw-0 LE/TE patch cells
# (paper Fig. 6a, Fig. 7, section IV.B): "piezoelectric layers (PZT5A) are embedded on the top and bottom
# surfaces", PZT5A 0.01 in each side of a 0.03 in aluminium core in the patch cells, total 0.05 in
# everywhere; lambda in the D110 of the aluminium panel (paper: 512 for the panel, 449 with the PZT).
# Same patches, control and simulation as isotropic_piezo_le_te.yaml (which keeps PZT over every cell).
panel:
  a: 0.305              # m (12 in), paper
  b: 0.305              # m (12 in), paper
  boundary: simply-supported
  layers:               # host: the aluminium panel, every cell outside the patches
    - {material: aluminum, thickness: 1.27e-3}   # 0.05 in
mesh: {nx: 10, ny: 10}  # paper: 10x10 mesh
modes:
  count: 16             # paper: 16 modes, (1,1) ... (4,4)
  mn_max: [4, 4]
aero:
  yaw_deg: 0.0
  lambda: 1500.0        # paper Fig. 7
  ca: 0.01              # paper
  lambda_reference: host   # paper: lambda in the aluminium panel's D110
damping: {modal_zeta: 0.01}   # paper: 1 % modal damping for all modes
piezo:
  # The yaw-0 optimum of `flutter place configs/isotropic_square_piezo.yaml` (NFCG rectangle
  # i 1-2, j 2-7; NKFEG i 8-9, j 2-7), as paper Fig. 6a; cells i + nx*j, i along x from the leading edge.
  patches:
    - {name: LE, cells: [21, 22, 31, 32, 41, 42, 51, 52, 61, 62, 71, 72]}
    - {name: TE, cells: [28, 29, 38, 39, 48, 49, 58, 59, 68, 69, 78, 79]}
  v_max: 152.0          # V, paper (E_max 600 kV/m x 0.254 mm = 152.4 V)
  stack:                # the patch cells: PZT5A in place of the outer aluminium (embedded)
    mode: replace
    layers:             # bottom -> top; voltage signs default to -1 (bottom) / +1 (top)
      - {material: pzt5a, thickness: 0.254e-3}     # 0.01 in, paper
      - {material: aluminum, thickness: 0.762e-3}  # 0.03 in
      - {material: pzt5a, thickness: 0.254e-3}     # 0.01 in, paper
control:
  controller: lqr-ekf
  r: 1.0                # R = r I (paper eq. 32; r not given in the paper)
  ekf_linearization: secant   # the paper's A + Delta A_q(x_hat)
sensors: {kind: charge}     # self-sensing: both patches sense and actuate
simulation:
  duration: 1.0         # s, horizon after the converged LCO
  control_on: 0.02      # s
  wmax_tol: 1.0e-3      # suppressed when W_max/h < 1e-3 over the last 10 % of the horizon
