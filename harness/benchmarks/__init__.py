"""Speed figures printed by `sma-cosim benchmark` and the sweep benchmarks."""
