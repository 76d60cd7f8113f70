"""Results files and the paper-style report (Table II, Figs. 1-2, significance tests)."""
