"""The default tolerances of a regression reference, apart from the comparison code so that
the command line can show them without importing pandas and scipy."""

RTOL = 1e-3
ATOL_OF_SPAN = 1e-3
