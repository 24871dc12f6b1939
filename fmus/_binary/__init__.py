"""The FMUs' native layer: `fmi2_cpython.c` (compiled by `sma-cosim build` into every FMU's
binaries/linux64/<modelIdentifier>.so) and `entry.py`, the Python it starts each instance with."""
