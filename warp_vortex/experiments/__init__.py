"""Experiments built on the engine and the analyses: the limit-cycle runs of the paper, integrator and
model studies, declarative TOML sweeps into HDF5, and the figures of the paper drawn from results files.
"""
