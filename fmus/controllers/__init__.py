"""Controller FMUs (P, PI, PI + feed-forward, NARMA-L2, command sources and maps).

Not built yet: issue 4 (PI family) and issue 6 (NARMA-L2). `sma-cosim build` skips a model
folder until it has a `slave.py` declaring `FMU_CLASSES`.
"""
