# grasp_trapezoid with the contact flags and frames from the simulated TacTip sensors.
name: grasp_trapezoid_tactile
object:
  shape: trapezoid
initial:
  q: [0.0248, -0.1565, 1.0064, 0.736, 0.0223, -0.021, 0.8035, 0.5999]
phases:
  closing_q: [0.0171, 0.1075, 0.978, 0.6722, 0.0154, 0.328, 0.5805, 0.4177]
contact_frames: tactile
tactile:
  weights: [sensor1_wide.pt, sensor2_wide.pt]
