"""The reference external controller: closes the loop from the published DBC alone."""
