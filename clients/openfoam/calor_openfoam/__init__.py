"""Couples OpenFOAM (the externalCoupled function object) to a Calor domain: see docs/openfoam.md."""

__version__ = "0.1.0"
