# Clamped PVDF bimorph cantilever (paper Fig. 2, Table 2): 10 cm x 0.5 cm, two 0.5 mm PVDF
# layers of opposite polarity; 1 V across the thickness; tip deflection 3.45e-7 m (Table 2).
panel:
  a: 0.10               # m, paper
  b: 0.005              # m, paper
  boundary: {x0: clamped, xa: free, y0: free, yb: free}   # cantilever, paper
  layers:               # bottom -> top
    - {material: pvdf, thickness: 0.5e-3, voltage_sign: -1}   # paper: opposite polarities
    - {material: pvdf, thickness: 0.5e-3, voltage_sign: 1}
mesh: {nx: 5, ny: 2}    # paper: 5x2 MIN3 mesh
modes: {count: 4}
piezo:
  patches:
    - {name: bimorph, cells: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]}
  v_max: 1.0            # V: the unit voltage of the paper's test (PVDF has no E_max in Table 1)
