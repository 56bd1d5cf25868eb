# The controller side of the deploy path on the Shadow Modular Grasper (`pinch-drake hardware
# hardware_smg`; the hand's side is the hand's driver or `pinch-drake fake-hand sim_smg_cube`):
# the same hand and pinching fingers as sim_smg_cube, the paper's hardware gains (section
# "Stable pinching experimental results"): f_d = 10 N, K_v = 0.07 per joint, r = 0.015 m.
# The object and initial grasp are the hand's business; only the controller block is read here.
name: hardware_smg
hand: smg
hand_fingers: [F1, F2]
controller:
  f_d: 10.0
  K_v: [0.07, 0.07, 0.07]
  r: 0.015
  control_period: 0.001
