"""SSP files: SSD/SSV read and written, the catalogue of thesis loops, the actuator loops,
the dist/ workspace."""
