"""NARMA-L2 training (spec 5, issue 6): data from the co-simulated bench, the companion-form
networks, Levenberg-Marquardt with scipy, the weight file the NarmaL2 FMU reads, the report."""
