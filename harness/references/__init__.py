"""Regression references: stored FMU outputs and their comparison."""
