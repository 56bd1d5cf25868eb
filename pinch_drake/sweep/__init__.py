"""Robustness sweeps: typed specs, resumable runs on a process pool or a Dask cluster, summaries."""
