# Yaw sweep of the isotropic PZT5A panel (paper Fig. 8): lambda_cr, LCO and lambda_max (LQR/EKF) per yaw
# for three patch configurations found by `flutter place configs/isotropic_square_piezo.yaml`
# (placement at lambda = 800, yaws 0..90: opt0, opt45 and the grouped 0LE/0TE/90LE/90TE of Fig. 6f).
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
  lambda: 900.0
  ca: 0.01              # paper
damping: {modal_zeta: 0.01}   # paper: 1 % modal damping for all modes
piezo:
  # Two self-sensing patches of 12 cells (2 x 6) laid out from paper Fig. 6a (yaw 0):
  # LE = leading edge (optimal actuator), TE = trailing edge (optimal sensor).
  # Cells are numbered i + nx*j, i along x from the leading edge.
  patches:
    - {name: LE, cells: [20, 21, 30, 31, 40, 41, 50, 51, 60, 61, 70, 71]}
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
sweep:
  yaw_deg: [0, 15, 30, 45, 60, 75, 90]
  configurations:
    opt0:
      - {name: 0LE, cells: [21, 22, 31, 32, 41, 42, 51, 52, 61, 62, 71, 72]}
      - {name: 0TE, cells: [28, 29, 38, 39, 48, 49, 58, 59, 68, 69, 78, 79]}
    opt45:
      - {name: 45LE, cells: [11, 12, 13, 21, 22, 23, 31, 32, 33, 41, 42, 43]}
      - {name: 45TE, cells: [67, 68, 69, 77, 78, 79, 87, 88, 89, 97, 98, 99]}
    grouped:
      - {name: 0LE, cells: [21, 22, 31, 32, 41, 42, 51, 52, 61, 62, 71, 72]}
      - {name: 0TE, cells: [28, 29, 38, 39, 48, 49, 58, 59, 68, 69, 78, 79]}
      - {name: 90LE, cells: [12, 13, 14, 15, 16, 17, 23, 24, 25, 26, 27]}
      - {name: 90TE, cells: [82, 83, 84, 85, 86, 87, 92, 93, 94, 95, 96, 97]}
