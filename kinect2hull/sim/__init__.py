"""Simulation loops: replay controllers on modelled robots and record what happens."""
