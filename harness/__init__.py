"""Design-time and run-time tooling around the FMUs: build, simulate, characterise, CLI."""
