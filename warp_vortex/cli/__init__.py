"""The ``warp-vortex`` command line: one parser (:mod:`.main`), the sweep and show commands
(:mod:`.sweep_commands`), and the one way every command reports an error (:mod:`.dispatch`).
"""
