"""h2lmi: H2-suboptimal distributed containment protocols.

Design protocols for containment control of multi-agent systems (the
paper's Riccati recipes as baselines), certify H2 bounds, and check every
bound against the exact H2 cost.

Quick start
-----------
>>> import h2lmi
>>> problem = h2lmi.builtin_problem("paper-homogeneous")
>>> result = h2lmi.design(problem, method="riccati")
>>> round(result.gamma, 4), round(result.h2_norm, 4), result.status
(288.2621, 3.2966, 'claimed')
"""

from . import errors
from ._version import __version__  # noqa: E402
from .batch.results import read_frame, read_rows
from .batch.spec import load_spec
from .batch.sweep import run_sweep
from .evaluate.apriori import AprioriCertificate, Spectrum, a_priori_certificate
from .evaluate.h2 import h2_cost
from .evaluate.h2cost import H2Cost
from .evaluate.optimal import lower_bound
from .evaluate.posteriori import a_posteriori_certificate
from .linalg.sdp import SolverSettings
from .methods.lmi_followers import lemma1_lmi
from .methods.registry import available_methods, design
from .methods.result import Design, Result, SavedGains, load_gains
from .methods.riccati import paper_heterogeneous_design, paper_homogeneous_design
from .model import generate
from .model.graph import Graph
from .model.io import builtin_problem, load_problem, problem_from_dict, save_problem
from .model.problem import (
    Agent,
    HeterogeneousProblem,
    HomogeneousProblem,
    Leader,
    solve_regulator_equations,
)
from .studies.compare import Comparison, compare

__all__ = [
    "errors", "Agent", "Leader", "Graph", "HomogeneousProblem",
    "HeterogeneousProblem", "solve_regulator_equations", "load_problem",
    "save_problem", "problem_from_dict", "builtin_problem", "design",
    "available_methods", "compare", "Comparison", "lower_bound", "lemma1_lmi",
    "SolverSettings", "a_posteriori_certificate", "a_priori_certificate",
    "AprioriCertificate", "Spectrum", "generate", "h2_cost", "H2Cost",
    "Design", "Result", "SavedGains", "load_gains", "run_sweep", "load_spec",
    "read_rows", "read_frame",
    "paper_homogeneous_design", "paper_heterogeneous_design", "__version__",
]
