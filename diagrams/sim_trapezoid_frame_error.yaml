# The robustness run of Fig. sysfp090err: sim_trapezoid with the measured contact surfaces off by
# 30 deg (finger 1) and 15 deg (finger 2), turned so that both look vertical: the fingers "feel"
# they hold a cube. The true faces are 30 and 15 deg from the vertical.
name: sim_trapezoid_frame_error
object:
  shape: trapezoid
  rpy_deg: [0.0, 0.0, 0.0]
controller:
  frame_error_deg: [-30.0, -15.0]
initial:
  tip1: [-0.045, 0.001, -0.006]
  tip2: [0.045, -0.001, 0.006]
