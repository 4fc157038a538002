"""The optional benchmark: ensemble-steps per second of the RK4 step and of a velocity evaluation, against
the NumPy peer (:mod:`warp_vortex.model.reference`), a JAX peer (extra ``peers``) and the peak of the device.
"""
