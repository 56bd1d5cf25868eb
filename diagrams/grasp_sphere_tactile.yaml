# grasp_sphere with the contact flags and frames from the simulated TacTip sensors.
name: grasp_sphere_tactile
object:
  shape: sphere
initial:
  q: [0.0286, 0.0704, 0.6474, 0.4936, 0.0298, -0.124, 1.1656, 0.8086]
phases:
  closing_q: [0.0123, 0.468, 0.3366, 0.2503, 0.0127, 0.279, 0.7673, 0.5323]
contact_frames: tactile
tactile:
  weights: [sensor1_wide.pt, sensor2_wide.pt]
