"""The bench layer: the method registry's users (rows, reproduce, sweeps, metrics, plots).

It imports the core and the methods (``trajopt.planner``, ``baselines``); nothing below imports it.
"""
