"""Coupling analysis: which inertia couplings a controller can drop, and what that costs.

``metrics`` (k_ij, coupling torques, flags), ``simplify`` (simplified models and their
torque errors), ``study`` (the two streaming passes), ``summary`` (the JSON summary),
``series`` (envelopes for plots), ``definite`` (positive-definiteness per sample).
"""
