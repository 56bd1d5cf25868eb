# A first sweep to try the command on (24 runs of 3 s, a few minutes on 2 cores):
#   pinch-drake sweep diagrams/sweeps/quick.yaml --out /tmp/sweep_quick
# The paper's cube and two shapes beyond the paper's, from three jittered starts each, with the
# measured contact frames exact or tilted by twice the tactile estimator's measured error.
base: sim_cube
duration: 3.0
# 1 ms instead of the scenarios' 0.1 ms: three times faster; see robustness_500.yaml for what
# that costs in accuracy.
plant_time_step: 0.001
grid:
  object: [cube, cylinder, polytope, ellipsoid]
  tactile_noise: [0.0, 2.0]
monte_carlo:
  samples: 3
  tip_jitter: 0.003
  object_jitter_deg: 3.0
