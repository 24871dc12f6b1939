"""The fmpy-based master algorithm: FMI host calls, the FMUs' logs, recorded results."""
