# The paper's cube (Fig. sys00): side 0.048 m, 0.0021 kg, f_d = 4 N, K_v = 0.07 per joint.
# The contacts start offset across the faces, so t1t2 starts well away from c1c2.
name: sim_cube
object:
  shape: cube
  rpy_deg: [0.0, 0.0, 0.0]
initial:
  tip1: [-0.04, 0.001, 0.012]
  tip2: [0.04, -0.001, -0.010]
