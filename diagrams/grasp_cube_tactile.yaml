# grasp_cube with the contact flags and frames from the simulated TacTip sensors: the switch to
# grasping waits for both sensors' e_SSIM contact flags (estimated every 0.1 s), as on the paper's
# hardware.
name: grasp_cube_tactile
object:
  shape: cube
initial:
  q: [0.0222, 0.0208, 0.7121, 0.54, 0.0222, -0.1416, 1.2087, 0.8323]
phases:
  closing_q: [0.0152, 0.5772, 0.1243, 0.0981, 0.0152, 0.2449, 0.8803, 0.5987]
contact_frames: tactile
tactile:
  weights: [sensor1_wide.pt, sensor2_wide.pt]
