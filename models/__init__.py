"""The KUKA LBR iiwa 7 R800 model files, shipped as package data.

Installed as ``drake_energy_ctrl.models``; see ``drake_energy_ctrl.robot.model``.
"""
