# The whole grasp on the paper's trapezoidal prism (cf. grasp_cube.yaml): the tips start 16 mm
# off the faces along their normals at sim_trapezoid's contact points and close towards 5 mm
# inside them; the object floats at rest (gravity off) until touched. Joint angles from IK.
name: grasp_trapezoid
object:
  shape: trapezoid
initial:
  q: [0.0248, -0.1565, 1.0064, 0.736, 0.0223, -0.021, 0.8035, 0.5999]
phases:
  closing_q: [0.0171, 0.1075, 0.978, 0.6722, 0.0154, 0.328, 0.5805, 0.4177]
