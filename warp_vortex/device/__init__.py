"""Device code: the Warp functions of the forces and mobility pair blocks, the kernels that evaluate them
for E ensembles at once (one module per kernel layout in :mod:`.layouts`, the adaptive kernels in
:mod:`.adaptive`) and one-shot evaluations (velocities, mobility matrices, Omega_N) in :mod:`.evaluate`.
"""
