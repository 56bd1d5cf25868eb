# The paper's stress-toy brain (Fig. 1), the softest of its objects: a foam ellipsoid (the bundled
# one, semi-axes 28, 24 and 20 mm, turned as in sim_ellipsoid so the first contacts are not
# antipodal). Its surface gives: point stiffness 1000 N/m against the tips' 20000 (in series
# 952 N/m, so f_d = 4 N squashes it by about 4 mm) and a lossy Hunt-Crossley dissipation of
# 20 s/m; for hydroelastic contact, a foam's modulus of 50 kPa (the tips' is 2 MPa). The whole
# grasp as in grasp_cube.yaml: the tips start 16 mm off the surface along its normals at
# sim_ellipsoid's contact points and close towards 5 mm inside it; the object floats at rest
# (gravity off) until touched. Joint angles from IK.
name: grasp_brain
object:
  shape: ellipsoid
  rpy_deg: [10.0, 25.0, 15.0]
  point_stiffness: 1000.0
  hydroelastic_modulus: 5.0e+4
  dissipation: 20.0
initial:
  q: [0.0737, -0.1304, 1.2204, 0.8353, 0.0738, 0.0257, 0.7235, 0.5459]
phases:
  closing_q: [0.0222, 0.265, 0.7677, 0.5346, 0.0222, 0.3476, 0.5445, 0.3936]
