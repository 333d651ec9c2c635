"""Design methods: the registry (:func:`h2lmi.design`), the paper's Riccati
recipe, the LMI alternation and its formulations, the peers, descent on
the exact cost, and the certified-bound method; their result types.
"""
