# The paper's trapezoidal prism (Fig. sys00, Fig. qdot): height 0.048 m, small base 0.0277 m,
# side faces at 30 deg (finger 1) and 15 deg (finger 2) from the vertical, 0.0021 kg.
# Finger 1 starts low and finger 2 high on the slanted faces: t1t2 starts 6.5 deg off c1c2.
name: sim_trapezoid
object:
  shape: trapezoid
  rpy_deg: [0.0, 0.0, 0.0]
initial:
  tip1: [-0.045, 0.001, -0.006]
  tip2: [0.045, -0.001, 0.006]
