# grasp_cube (closing, then grasping) with gravity on the fingers and on a 50 g cube (issue 16).
# The cube starts at rest between the open fingers and falls until they close on it; the
# controller carries the fingers' weight (gravity_compensation) and, once grasping, the cube's
# known weight (load_mass); docs/beyond_the_paper.md.
name: grasp_cube_gravity
object:
  shape: cube
  mass: 0.05
gravity: true
gravity_on_fingers: true
controller:
  gravity_compensation: true
  load_mass: 0.05
initial:
  q: [0.0222, 0.0208, 0.7121, 0.54, 0.0222, -0.1416, 1.2087, 0.8323]
phases:
  closing_q: [0.0152, 0.5772, 0.1243, 0.0981, 0.0152, 0.2449, 0.8803, 0.5987]
