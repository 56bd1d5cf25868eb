# A convex shape beyond the paper's: the ellipsoid of models/sdf/ellipsoid.sdf (semi-axes 28, 24
# and 20 mm), turned so that the normals at the tips' first contacts are not antipodal.
name: sim_ellipsoid
object:
  shape: ellipsoid
  rpy_deg: [10.0, 25.0, 15.0]
initial:
  tip1: [-0.040, 0.002, -0.006]
  tip2: [0.040, -0.002, 0.006]
