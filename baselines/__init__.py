"""Baselines the thesis planner is measured against (ILA, TOPP-RA, convex and CasADi time-optimal methods).

Each module exposes a planner returning the shared :class:`trajopt.core.result.Result`.
"""
