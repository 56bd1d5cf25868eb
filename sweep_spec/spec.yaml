base: sim_cube
duration: 0.01
monte_carlo:
  samples: 1
