"""The runtime: the bench assembled from a profile, its clock and its scheduler."""
