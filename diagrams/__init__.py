"""Scenario files (YAML), shipped as package data ``drake_energy_ctrl.scenarios``."""
