"""The core layer: robot models, kinematics, tasks, the trajectory type, validation, constraint sets, results.

Nothing here imports a method (``trajopt.planner``, ``baselines``) or the bench layer (``trajopt.bench``).
"""
