"""FMU sources: each sub-package is one model folder; `_runtime` is bundled into every FMU.

Inside a built FMU this package is copied as `_smacosim_<ModelIdentifier>`, so the FMUs never
import each other's (or the host's) copy of this code. Model code therefore uses relative
imports only.
"""
