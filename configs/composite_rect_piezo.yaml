# Rectangular SS graphite/epoxy panel 38.1 x 30.5 cm with PZT5A actuator layers replacing the
# outer 0-deg plies, [pzt/45/-45/90]s (paper section IV.D, Figs. 9 and 10).
# Placement of actuators only (NFCG); displacement sensors for the estimator.
panel:
  a: 0.381              # m (15 in), paper
  b: 0.305              # m (12 in), paper
  boundary: simply-supported
  layers:               # bottom -> top; PZT5A voltage signs default to -1 (bottom) / +1 (top)
    - {material: pzt5a, thickness: 0.15e-3}                          # replaces the 0-deg ply, paper (0.006 in)
    - {material: graphite_epoxy, thickness: 0.15e-3, angle_deg: 45}
    - {material: graphite_epoxy, thickness: 0.15e-3, angle_deg: -45}
    - {material: graphite_epoxy, thickness: 0.15e-3, angle_deg: 90}
    - {material: graphite_epoxy, thickness: 0.15e-3, angle_deg: 90}
    - {material: graphite_epoxy, thickness: 0.15e-3, angle_deg: -45}
    - {material: graphite_epoxy, thickness: 0.15e-3, angle_deg: 45}
    - {material: pzt5a, thickness: 0.15e-3}                          # replaces the 0-deg ply, paper
mesh: {nx: 10, ny: 10}  # paper: 10x10 MIN3 mesh
modes: {count: 16}      # paper: lowest 16 modes
aero:
  yaw_deg: 0.0
  lambda: 0.0
  ca: 0.01              # paper
damping: {modal_zeta: 0.01}   # paper: 1 % modal damping
piezo:
  patches: all-cells    # 10 x 10 actuator elements top and bottom (paper), cell c = i + 10 j
  v_max: 91.2           # V, paper
control:
  controller: lqr-ekf
  r: 1.0                # R = r I (r not given in the paper)
  ekf_linearization: secant
sensors:                # paper: displacement sensors at (3a/4, b/2), (3a/4, 3b/4), (a/2, 3b/4)
  kind: displacement
  points:
    - [0.28575, 0.1525]
    - [0.28575, 0.22875]
    - [0.1905, 0.22875]
simulation:
  duration: 1.0         # s, horizon after the converged LCO
  control_on: 0.02
  wmax_tol: 1.0e-3
placement:
  lambda: 800.0         # paper
  yaw_deg: [0, 15, 30, 45, 60, 75, 90]
  n_elements: 12
sweep:
  yaw_deg: [0, 15, 30, 45, 60, 75, 90]
