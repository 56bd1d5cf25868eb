# A convex shape beyond the paper's: the ellipsoid of models/sdf/ellipsoid.sdf (semi-axes 28, 24
# and 20 mm). The tips start off the x axis, where the normals are not antipodal.
name: sim_ellipsoid
object:
  shape: ellipsoid
initial:
  tip1: [-0.040, 0.004, -0.016]
  tip2: [0.040, -0.004, 0.014]
