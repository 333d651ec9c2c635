"""What gains are worth: the exact H2 cost (structured and through the full
error system), a-posteriori and a-priori certificates, the paper's
inequalities checked in floating point, the lower bound, and
extended-precision references.
"""
