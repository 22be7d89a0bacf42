"""Solvers of the prepared engine: time marching (``march``) with scheduled callbacks, the
coarse-to-fine start (``start``)."""
