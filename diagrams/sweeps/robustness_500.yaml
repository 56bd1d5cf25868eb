# Where does the grasp break? 6 objects x 84 Monte Carlo draws = 504 runs (benchmarks/bench_sweep.py
# runs it and reports the time). Each draw jitters the start (tips by up to 3 mm per axis, the
# object by up to 3 deg per angle) and draws f_d, K_v, friction, a systematic frame error and a
# tactile noise level uniformly in the ranges below; draw k is the same at every object.
#
# A run: 6 s simulated at a 1 ms plant step (the scenarios' 0.1 ms is three times slower). At
# 1 ms Drake's regularised friction lets loaded contacts creep ten times faster (scenario.py):
# the nominal sphere and trapezoid end with joint speeds of 3e-3 and 7e-3 rad/s (measured), above
# the 1e-3 rad/s of issue #2's criteria, so here the speed limits are raised to that creep floor
# (joints 1e-2 rad/s, object 2e-3 m/s and 2e-2 rad/s). Force error <= 2 %, t1t2/c1c2 <= 0.5 deg
# and beta residuals <= 0.5 deg stay as in issue #2. "Converged" means: at the equilibrium, and
# still, within 6 s (the nominal cube settles in 3.0 s, the ellipsoid in 5.1 s at 1 ms; jittered
# trapezoids take up to 27 s at 0.1 ms, benchmarks/results/convergence_tip3mm_object3deg.json).
base: sim_cube
duration: 6.0
plant_time_step: 0.001
convergence:
  force_error_rel: 0.02
  parallel_angle_deg: 0.5
  joint_speed: 0.01
  object_linear_speed: 0.002
  object_angular_speed: 0.02
  beta_residual_deg: 0.5
grid:
  object: [cube, trapezoid, sphere, ellipsoid, cylinder, polytope]
monte_carlo:
  samples: 84
  seed: 0
  tip_jitter: 0.003
  object_jitter_deg: 3.0
  f_d: [1.0, 10.0]
  K_v: [0.02, 0.2]
  friction: [0.2, 1.2]
  frame_error_deg: [0.0, 30.0]
  tactile_noise: [0.0, 4.0]
