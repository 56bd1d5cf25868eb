"""Analysis of logged runs (not systems): equilibrium conditions, metrics, storage function, plots."""
