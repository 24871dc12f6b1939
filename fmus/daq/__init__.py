"""The bench between controller and wire: electronic load (actuation) and DAQ (sensing).

Not built yet: issue 3. `sma-cosim build` skips a model folder until it has a `slave.py`
declaring `FMU_CLASSES`.
"""
