"""Analysis of runs against measurements: the paper's adequacy check (§5, eq. 9)."""
