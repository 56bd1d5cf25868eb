# The paper's cube (Fig. sys00): side 0.048 m, 0.0021 kg, f_d = 4 N, K_v = 0.07 per joint.
# The cube starts yawed and the two contacts are offset, so t1t2 starts well away from c1c2.
name: sim_cube
object:
  shape: cube
  position: [0.0, 0.0, 0.0]
  rpy_deg: [0.0, 0.0, 10.0]
initial:
  tip1: [-0.04, 0.006, 0.008]
  tip2: [0.04, -0.004, -0.006]
