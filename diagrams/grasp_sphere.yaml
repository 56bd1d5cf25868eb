# The whole grasp on the paper's sphere (cf. grasp_cube.yaml): the tips start 16 mm off the
# surface along its normals at sim_sphere's contact points and close towards 5 mm inside it; the
# object floats at rest (gravity off) until touched. Joint angles from IK.
name: grasp_sphere
object:
  shape: sphere
initial:
  q: [0.0286, 0.0704, 0.6474, 0.4936, 0.0298, -0.124, 1.1656, 0.8086]
phases:
  closing_q: [0.0123, 0.468, 0.3366, 0.2503, 0.0127, 0.279, 0.7673, 0.5323]
