"""The engine: integration methods as data (:mod:`.tableaus`), the public stepper of E ensembles
(:mod:`.stepper`), ``simulate`` and the Trajectory it returns, continuation of runs in segments, and timing.
"""
