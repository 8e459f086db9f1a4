"""radixk_exp: run the paper's studies with radixk-sim and report them.

Standard library only (plots use matplotlib, imported lazily in
radixk_exp.plots so the sweep runner works without it).

Modules:
  sweep   -- resumable, concurrent sweep runner (JSON-lines results keyed by
             a stable hash of each run point's options)
  paper   -- the paper's target-k tables and the k factoring rule
  phases  -- reading radixk's per-rank phase log (phases.csv)
  volume  -- the volume workload's settings (studies 5 and 6)
"""

__all__ = ["sweep", "paper", "phases", "volume"]
