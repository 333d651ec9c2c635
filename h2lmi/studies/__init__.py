"""Studies built on designs: comparisons, the paper's section 5, simulation
and figures.
"""
