# Square SS aluminium panel with PZT5A layers and the paper's yaw-0 LE/TE patches (Fig. 6a, Fig. 7).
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
  lambda: 1500.0        # paper Fig. 7
  ca: 0.01              # paper
damping: {modal_zeta: 0.01}   # paper: 1 % modal damping for all modes
piezo:
  # Two self-sensing patches of 12 cells (2 x 6): the yaw-0 optimum of `flutter place
  # configs/isotropic_square_piezo.yaml` (NFCG rectangle i 1-2, j 2-7; NKFEG i 8-9, j 2-7), as paper Fig. 6a:
  # LE = leading edge (optimal actuator), TE = trailing edge (optimal sensor).
  # Cells are numbered i + nx*j, i along x from the leading edge.
  patches:
    - {name: LE, cells: [21, 22, 31, 32, 41, 42, 51, 52, 61, 62, 71, 72]}
    - {name: TE, cells: [28, 29, 38, 39, 48, 49, 58, 59, 68, 69, 78, 79]}
  v_max: 152.0          # V, paper (E_max 600 kV/m x 0.254 mm = 152.4 V)
control:
  controller: lqr-ekf
  r: 1.0                # R = r I (paper eq. 32; r not given in the paper)
  ekf_linearization: secant   # the paper's A + Delta A_q(x_hat)
sensors: {kind: charge}     # self-sensing: both patches sense and actuate
simulation:
  duration: 1.0         # s, horizon after the converged LCO (0.3 s cuts slow but real decays short)
  control_on: 0.02      # s
  wmax_tol: 1.0e-3      # suppressed when W_max/h < 1e-3 over the last 10 % of the horizon
