# A grid at the scenarios' own 0.1 ms plant step and issue #2's criteria as they are (slow: ~20 s
# of CPU per run): the paper's three objects against the systematic error of Fig. sysfp090err
# (0..30 deg, both contacts) and the tactile noise (0..3 x the estimator's measured error),
# 5 jittered starts each: 3 x 4 x 4 x 5 = 240 runs of 8 s.
base: sim_cube
duration: 8.0
grid:
  object: [cube, trapezoid, sphere]
  frame_error_deg: [0.0, 10.0, 20.0, 30.0]
  tactile_noise: [0.0, 1.0, 2.0, 3.0]
monte_carlo:
  samples: 5
  tip_jitter: 0.003
