"""Studies: each regenerates one piece of the paper's evidence (cases, runs, figures, tables)."""
