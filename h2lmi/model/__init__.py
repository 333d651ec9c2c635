"""The problem data: agents, leaders, graphs, problems, simulation scenarios;
reading and writing problem files, and random problem generators.
"""

from .problem import (
    Agent,
    HeterogeneousProblem,
    HomogeneousProblem,
    Leader,
    solve_regulator_equations,
)

__all__ = ["Agent", "Leader", "HomogeneousProblem", "HeterogeneousProblem",
           "solve_regulator_equations"]
