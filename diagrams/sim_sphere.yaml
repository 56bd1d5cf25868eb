# The paper's sphere (Fig. sys00): radius 0.024 m, 0.0021 kg. The contacts start off a
# diameter, so t1t2 and c1c2 (which passes near the centre) are far from parallel.
name: sim_sphere
object:
  shape: sphere
  rpy_deg: [0.0, 0.0, 0.0]
initial:
  tip1: [-0.04, 0.001, 0.010]
  tip2: [0.04, -0.001, -0.006]
