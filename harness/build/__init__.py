"""The FMUs built from fmus/: our FMI binary compiled, archives packed reproducibly, the
variable tables of the guide."""
