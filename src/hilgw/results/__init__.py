"""What a run leaves behind: the saved rows as CSV, the per-mode summary, the plot."""
