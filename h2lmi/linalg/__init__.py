"""Numerical linear algebra the rest builds on: Riccati and Lyapunov solvers,
floating-point checks (definiteness, Hurwitz), sparse spectra of graph
Laplacians, and cvxpy solver settings for semidefinite programs.
"""
