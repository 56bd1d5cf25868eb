# sim_sphere with the controller's contact frames from the simulated TacTip sensors (section
# "dnn"): images rendered from the contact, processed, and read by each sensor's pose network.
name: sim_sphere_tactile
object:
  shape: sphere
  rpy_deg: [0.0, 0.0, 0.0]
initial:
  tip1: [-0.04, 0.001, 0.010]
  tip2: [0.04, -0.001, -0.006]
contact_frames: tactile
tactile:
  # The grasps roll the tips far round the dome (pitch -54..73 deg in the tip frame, measured):
  # beyond the paper's +-6 deg, so these networks are trained on roll +-16, pitch +-75 deg.
  weights: [sensor1_wide.pt, sensor2_wide.pt]
