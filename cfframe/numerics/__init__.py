"""Shared numerics: maths and machine control every method shares.

Nothing here knows the physics or a discretization; the core (``evolve``, ``bench``,
``fields``) and the plugins use it through the public modules, e.g.
:mod:`cfframe.numerics.threads`.
"""
