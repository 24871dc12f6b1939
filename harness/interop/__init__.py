"""The loops in third-party tools: self-contained exports, and runs in other masters.

- `export`: a loop's FMUs copied with the loop's parameters as their start values (for
  tools that read only components and connections), plus the SSD, folder and .ssp;
- `tools`: how each third-party master installed here runs an SSP (libcosim, ecos, fmpy's
  `simulate_ssp`, fmu-manipulation-toolbox's container), each returning the table
  `harness.master.algorithm.run` returns, or saying why it cannot run;
- `crosscheck`: every tool x loop against our Jacobi run, as a matrix.

Nothing here is imported by the master or the catalogue: the arrows point into them only.
"""

#: the third-party masters `tools` runs (here so that the command line lists them without
#: importing the runners and pandas)
TOOLS = ("libcosim", "ecos", "fmpy-ssp", "container-fmpy", "container-c-host")
