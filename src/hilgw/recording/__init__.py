"""Recording: every run written continuously, from start to stop, to TDMS, CSV and a
candump log (:mod:`hilgw.recording.endpoint` is the runtime's side of it)."""
