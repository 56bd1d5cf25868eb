# The paper's whole grasp (section "System Integration") on the cube of sim_cube.yaml: the fingers
# start open (tip centres 55 mm either side of the cube's centre, 16 mm clear of its faces) and
# close in position mode towards targets 5 mm inside the faces (tip centres at +-34 mm; the same
# off-centre y, z offsets as sim_cube), until both tips detect contact; then torque mode under
# eq. (control). Before contact the object is held in place by having nothing act on it: gravity
# is off (the scenario default) and it starts at rest, so it floats where it is until touched.
# Joint angles from IK (pinch_drake.initial.solve_finger_ik) for those tip-centre targets.
name: grasp_cube
object:
  shape: cube
initial:
  q: [0.0222, 0.0208, 0.7121, 0.54, 0.0222, -0.1416, 1.2087, 0.8323]
phases:
  closing_q: [0.0152, 0.5772, 0.1243, 0.0981, 0.0152, 0.2449, 0.8803, 0.5987]
