"""The physics every evaluator shares: the rider and bike's parameters, the exact
kinematics of a point on the ribbon and the state equations (numpy, CasADi and numba from
one source), the loads the envelope is queried with, and the compiled per-point kernels of
the envelope query and the env's step.

May import: ``descent_env.errors``, ``descent_env.paths``. A road is read through its
public attributes only (``road.sample``), so the road model need not be imported here.
"""
