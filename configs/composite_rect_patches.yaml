# Rectangular SS graphite/epoxy [0/45/-45/90]s panel 38.1 x 30.5 x 0.12 cm with PZT5A actuators replacing
# the outer 0-deg plies only in the patch cells (paper section IV.D, Figs. 9f and 10): [pzt/45/-45/90]s
# in the patches, [0/45/-45/90]s elsewhere; lambda in the D110 of the graphite/epoxy panel (the paper
# compares with its lambda_cr = 315, 250, 185 at yaw 0, 45, 90 deg).
# The two actuators of the grouped configuration of `flutter place configs/composite_rect_piezo.yaml`
# (0 deg: NFCG rectangle i 1-2, j 2-7; 90 deg: i 2-7, j 1-2 without the shared cell); displacement sensors.
panel:
  a: 0.381              # m (15 in), paper
  b: 0.305              # m (12 in), paper
  boundary: simply-supported
  layers:               # host, bottom -> top, [0/45/-45/90]s, paper
    - {material: graphite_epoxy, thickness: 0.15e-3, angle_deg: 0}
    - {material: graphite_epoxy, thickness: 0.15e-3, angle_deg: 45}
    - {material: graphite_epoxy, thickness: 0.15e-3, angle_deg: -45}
    - {material: graphite_epoxy, thickness: 0.15e-3, angle_deg: 90}
    - {material: graphite_epoxy, thickness: 0.15e-3, angle_deg: 90}
    - {material: graphite_epoxy, thickness: 0.15e-3, angle_deg: -45}
    - {material: graphite_epoxy, thickness: 0.15e-3, angle_deg: 45}
    - {material: graphite_epoxy, thickness: 0.15e-3, angle_deg: 0}
mesh: {nx: 10, ny: 10}  # paper: 10x10 MIN3 mesh
modes: {count: 16}      # paper: lowest 16 modes
aero:
  yaw_deg: 0.0
  lambda: 0.0
  ca: 0.01              # paper
  lambda_reference: host   # lambda in the graphite/epoxy panel's D110
damping: {modal_zeta: 0.01}   # paper: 1 % modal damping
piezo:
  patches:              # cells i + 10 j, i along x from the leading edge
    - {name: 0LE, cells: [21, 22, 31, 32, 41, 42, 51, 52, 61, 62, 71, 72]}
    - {name: 90LE, cells: [12, 13, 14, 15, 16, 17, 23, 24, 25, 26, 27]}
  v_max: 91.2           # V, paper
  stack:                # the patch cells: PZT5A in place of the 0-deg plies (embedded), paper
    mode: replace
    layers:             # bottom -> top; PZT5A voltage signs default to -1 (bottom) / +1 (top)
      - {material: pzt5a, thickness: 0.15e-3}                          # 0.006 in, paper
      - {material: graphite_epoxy, thickness: 0.15e-3, angle_deg: 45}
      - {material: graphite_epoxy, thickness: 0.15e-3, angle_deg: -45}
      - {material: graphite_epoxy, thickness: 0.15e-3, angle_deg: 90}
      - {material: graphite_epoxy, thickness: 0.15e-3, angle_deg: 90}
      - {material: graphite_epoxy, thickness: 0.15e-3, angle_deg: -45}
      - {material: graphite_epoxy, thickness: 0.15e-3, angle_deg: 45}
      - {material: pzt5a, thickness: 0.15e-3}                          # 0.006 in, paper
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
sweep:
  yaw_deg: [0, 15, 30, 45, 60, 75, 90]
