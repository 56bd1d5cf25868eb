# The paper's empty cardboard box (Fig. real), which deforms under the grasp: the thin box of
# models/sdf/box_thin.sdf (40 mm across the grip, 10 g) whose walls give like cardboard panels:
# point stiffness 2500 N/m against the tips' 20000 (in series 2222 N/m: about 2 mm at
# f_d = 4 N), dissipation 10 s/m; hydroelastic modulus 200 kPa. A rigid body cannot buckle into
# the paper's trapezoid; the walls' compliance is what is modelled. The tips start 16 mm off
# the side walls (finger 1 4 mm above the centre, finger 2 8 mm below, so t1t2 starts off c1c2)
# and close towards 5 mm inside them; the box floats at rest (gravity off) until touched. Joint
# angles from IK.
name: grasp_box_soft
object:
  shape: ../models/sdf/box_thin.sdf
  point_stiffness: 2500.0
  hydroelastic_modulus: 2.0e+5
  dissipation: 10.0
initial:
  q: [0.0204, 0.0087, 0.8633, 0.6284, 0.0204, -0.0639, 1.1194, 0.7744]
phases:
  closing_q: [0.0143, 0.4678, 0.4122, 0.2983, 0.0143, 0.3371, 0.7537, 0.5165]
