"""Every number the paper's Section 5 prints, recomputed.

:func:`reproduce` runs the paper's two examples through the paper's own
recipes (Theorem 8 / Remark 4 and Theorem 2 / Remark 1, ``delta = eta =
1e-3``) and compares each printed number with ours at the printed precision.
Printed values that are typos (docs/theory.md section 8) are compared with their
corrected form and marked as such.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._json import jsonable
from ..methods.registry import design
from ..model.io import builtin_problem

__all__ = ["Row", "Reproduction", "reproduce"]


@dataclass(frozen=True, eq=False)
class Row:
    """One printed number (or matrix) of Section 5 next to ours.

    Attributes
    ----------
    example : {"homogeneous", "heterogeneous"}
    quantity : str
    printed : str
        As the paper prints it.
    ours : ndarray
    expected : ndarray
        The printed value, corrected where docs/theory.md section 8 documents a typo.
    relation : {"=", "<"}
        ``"="``: agreement to ``digits`` decimals; ``"<"``: ours below the
        printed value (the paper's a-priori bounds).
    digits : int
    note : str
    repeated : bool
        ``ours`` stacks one value per follower, expected to be identical
        (shown once when they agree at the printed precision).
    """

    example: str
    quantity: str
    printed: str
    ours: np.ndarray
    expected: np.ndarray
    relation: str = "="
    digits: int = 4
    note: str = ""
    repeated: bool = False

    @property
    def agrees(self):
        """Whether ours matches the (corrected) printed value."""
        ours, exp = np.asarray(self.ours, float), np.asarray(self.expected, float)
        if self.relation == "<":
            return bool(np.all(ours < exp))
        if ours.shape != exp.shape:
            return False
        return bool(np.all(np.abs(ours - exp) <= 0.5 * 10.0**-self.digits
                           * (1 + 1e-9) + 1e-12))

    def ours_text(self):
        """Ours, formatted at the printed precision."""
        a = np.round(np.asarray(self.ours, float), self.digits) + 0.0  # no -0
        fmt = f"{{:.{self.digits}f}}"
        if a.ndim == 0:
            return fmt.format(float(a))
        reps = ""
        if self.repeated and np.all(a == a[:1]):
            k = a.shape[0]
            reps, a = ("  (both identical)" if k == 2
                       else f"  (identical for all {k})"), a[0]

        def fmt_arr(x):
            if x.ndim == 0:
                return fmt.format(float(x))
            if x.ndim == 1:
                return "[" + " ".join(fmt.format(v) for v in x) + "]"
            return "[" + " ".join(fmt_arr(r) for r in x) + "]"
        return fmt_arr(a) + reps


@dataclass(frozen=True, eq=False)
class Reproduction:
    """The reproduction of Section 5 (see :func:`reproduce`)."""

    rows: tuple
    homogeneous: object  # Result
    heterogeneous: object  # Result

    @property
    def all_agree(self):
        """True when every row agrees."""
        return all(r.agrees for r in self.rows)

    def to_dict(self):
        """The ``h2lmi paper --json`` document."""
        ho, he = self.homogeneous, self.heterogeneous
        hod, hed = ho.design.data, he.design.data
        return jsonable({
            "homogeneous": {
                "lambda_min": hod["lambda_min"], "lambda_max": hod["lambda_max"],
                "c_p": hod["c_p"], "F": ho.F, "G": ho.G, "gamma": ho.gamma,
                "J": ho.J, "h2_norm": ho.h2_norm, "status": ho.status},
            "heterogeneous": {
                "lambda_max": hed["lambda_max"], "F": list(he.F),
                "G": list(he.G), "S": hed["S"], "gamma": he.gamma,
                "J": he.J, "h2_norm": he.h2_norm, "status": he.status,
                "Pi": [pg[0] for pg in self._het_problem.regulation],
                "Gamma": [pg[1] for pg in self._het_problem.regulation]},
            "comparison": [
                {"example": r.example, "quantity": r.quantity,
                 "printed": r.printed, "ours": r.ours, "relation": r.relation,
                 "agrees": r.agrees, "note": r.note} for r in self.rows],
        })

    def table(self):
        """A plain-text table of every row."""
        head = ("example", "quantity", "paper", "ours", "agrees")
        body = [(r.example, r.quantity, r.printed,
                 ("< " if r.relation == "<" else "") + r.ours_text()
                 if r.relation == "=" else r.ours_text(),
                 ("yes" if r.agrees else "NO") + (f"  ({r.note})" if r.note else ""))
                for r in self.rows]
        w = [max(len(str(x[i])) for x in [head] + body) for i in range(4)]
        lines = ["  ".join(str(x[i]).ljust(w[i]) for i in range(4)) + "  " + x[4]
                 for x in [head] + body]
        lines.insert(1, "-" * (sum(w) + 8 + 10))
        return "\n".join(lines)


def _homogeneous_rows(ho):
    """Section 5.1's printed numbers next to the recipe's design ``ho``."""
    d = ho.design.data
    return [
        Row("homogeneous", "lambda_1", "0.6856", d["lambda_min"], 0.6856),
        Row("homogeneous", "lambda_6", "5.8245", d["lambda_max"], 5.8245),
        Row("homogeneous", "c_p", "0.0089", d["c_p"], 0.0089),
        Row("homogeneous", "F", "[-0.9439 -0.7750 -0.6738]", ho.F.ravel(),
            np.array([-0.9439, -0.7750, -0.6738])),
        Row("homogeneous", "G^T", "[-0.0502 -0.3429 -0.0337]", ho.G.ravel(),
            np.array([-0.0502, -0.3429, -0.0337])),
        Row("homogeneous", "6(tr(C1QPQC1^T) + l6^4 tr(C2QC2^T))", "288.2621",
            ho.gamma, 288.2621),
        Row("homogeneous", "gamma below the target", "289", ho.gamma, 289.0,
            relation="<"),
        Row("homogeneous", "||T||_H2", "3.2966", ho.h2_norm, 3.2966),
        Row("homogeneous", "||T||_H2 below sqrt(289)", "17", ho.h2_norm, 17.0,
            relation="<"),
    ]

def _heterogeneous_rows(he, het):
    """Section 5.2's printed numbers next to the recipe's design ``he`` of
    the problem ``het``."""
    l6 = he.design.data["lambda_max"]
    rows = [Row("heterogeneous", "lambda_6", "5.8245", l6, 5.8245)]
    het_reg = het.regulation
    rows.append(Row("heterogeneous", "Pi_i (all i)", "[[1 0] [0 1] [0 0]]",
                    np.array([pg[0] for pg in het_reg]),
                    np.array([[[1, 0], [0, 1], [0, 0]]] * 6, float),
                    repeated=True))
    rows.append(Row("heterogeneous", "Gamma_i (all i)", "[1 0]",
                    np.array([pg[1].ravel() for pg in het_reg]),
                    np.array([[0.0, 1.0]] * 6),
                    note="paper typo: [0 1] solves (regulation), docs/theory.md s. 8",
                    repeated=True))
    F_pr = {1: [-1.0005, -1.7329, -0.7326], 2: [-1.0005, -1.2345, -0.4951],
            3: [-1.0005, -1.0327, -0.3982]}
    G_pr = {1: [0.3051, 0.0433, 0.0157], 2: [0.2712, 0.0265, 0.0121],
            3: [0.2534, 0.0187, 0.0111]}
    S_pr = {1: 0.5630, 2: 0.3917, 3: 0.3350}
    for k in (1, 2, 3):
        idx = (k - 1, k + 2)
        txt = " ".join(f"{x:.4f}" for x in F_pr[k])
        rows.append(Row("heterogeneous", f"F_{k} = F_{k + 3}", f"[{txt}]",
                        np.array([he.F[i].ravel() for i in idx]),
                        np.array([F_pr[k]] * 2), repeated=True))
    for k in (1, 2, 3):
        idx = (k - 1, k + 2)
        txt = " ".join(f"{x:.4f}" for x in G_pr[k])
        rows.append(Row("heterogeneous", f"G_{k}^T = G_{k + 3}^T", f"[{txt}]",
                        np.array([he.G[i].ravel() for i in idx]),
                        -np.array([G_pr[k]] * 2),
                        note="sign corrected: G_i = -Q_i C1i^T, docs/theory.md s. 8",
                        repeated=True))
    S = he.design.data["S"]
    for k in (1, 2, 3):
        rows.append(Row("heterogeneous", f"S_{k} = S_{k + 3}", f"{S_pr[k]:.4f}",
                        np.array([S[k - 1], S[k + 2]]), np.array([S_pr[k]] * 2),
                        repeated=True))
    rows += [
        Row("heterogeneous", "gamma/(6 l6^2) for gamma = 115", "0.5650",
            115 / (6 * l6**2), 0.5650),
        Row("heterogeneous", "max_i S_i below gamma/(6 l6^2)", "0.5650",
            S.max(), 115 / (6 * l6**2), relation="<"),
        Row("heterogeneous", "||T||_H2", "6.2937", he.h2_norm, 6.2937),
        Row("heterogeneous", "||T||_H2 below sqrt(115)", "10.7238", he.h2_norm,
            10.7238, relation="<"),
    ]
    return rows


def reproduce(*, delta=1e-3, eta=1e-3):
    """Recompute Section 5 of the paper.

    Returns
    -------
    Reproduction
    """
    hom = builtin_problem("paper-homogeneous")
    het = builtin_problem("paper-heterogeneous")
    ho = design(hom, "riccati", delta=delta, eta=eta)
    he = design(het, "riccati", delta=delta, eta=eta)
    rows = _homogeneous_rows(ho) + _heterogeneous_rows(he, het)
    rep = Reproduction(tuple(rows), ho, he)
    object.__setattr__(rep, "_het_problem", het)
    return rep
