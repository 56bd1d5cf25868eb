"""`pinch-drake reproduce`: every result of the paper a simulation can regenerate, in one run.

``steps`` runs the experiments and keeps their figures, ``render`` draws Fig. sys00, ``report``
writes RESULTS.md (each result beside the paper's statement or number), ``commands`` is the CLI.
"""
