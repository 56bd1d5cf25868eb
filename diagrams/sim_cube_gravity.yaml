# sim_cube with gravity on the fingers and on the object, the cube made 50 g (issue 16): the
# controller carries the fingers' weight from its own plant (gravity_compensation) and the
# object's known weight (load_mass, m g / 2 on each tip; docs/beyond_the_paper.md).
name: sim_cube_gravity
object:
  shape: cube
  rpy_deg: [0.0, 0.0, 0.0]
  mass: 0.05
gravity: true
gravity_on_fingers: true
controller:
  gravity_compensation: true
  load_mass: 0.05
initial:
  tip1: [-0.04, 0.001, 0.012]
  tip2: [0.04, -0.001, -0.010]
