# The Shadow Modular Grasper-like hand (pinch_drake/hand.py, models/sdf/smg_finger.sdf) pinching
# the paper's cube (side 0.048 m, 0.0021 kg) with fingers F1 and F2 and the paper's hardware gains
# (section "Stable pinching experimental results"): f_d = 10 N, K_v = 0.07 per joint, r = 0.015 m.
# F1 and F2 pinch along the hand's x axis at y = -22.5 mm (their bases' line); F3 leans away.
# The cube's faces are where the tips are right above the finger bases: the tips start 13 mm
# apart in height (t1t2 5.6 deg from c1c2). Tips offset sideways instead are out of reach: the
# base joints (+-45 deg) already turn each finger by 30 deg to face the other.
name: sim_smg_cube
hand: smg
hand_fingers: [F1, F2]
object:
  shape: cube
  position: [0.0, -0.0225, 0.108]
controller:
  f_d: 10.0
  K_v: [0.07, 0.07, 0.07]
  r: 0.015
initial:
  tip1: [-0.039, -0.0225, 0.1145]
  tip2: [0.039, -0.0225, 0.1015]
