"""The model: the physical setup of a ring (Scene, units, clusters), the hydrodynamic models as a choice,
and NumPy/SciPy references of the mobility (exact two-sphere functions, Stokesian dynamics, the RK4 peer).

Nothing here imports Warp: the layers above evaluate this model on a device and check against it.
"""
