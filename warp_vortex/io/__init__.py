"""Files: the results layout in HDF5 (:mod:`.results`), resumable output (:mod:`.resumable`), run checkpoints,
the input and output files of the commands, and attributes read back as plain Python.
"""
