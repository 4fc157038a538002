"""First-order-in-a/R eigenvalues of the regular three-sphere cluster (Oseen), with sympy.

Run: python docs/derivations/n3_eigenvalues.py

Uses the linearised equations of warp_vortex.analysis.linear_stability (derived by hand and
checked against the numeric Jacobian of the Warp velocity field): each pair
term is (3 / 4X) times a function of Phi = Phi_ij, with X = 2 R sin(Phi/2).
For N = 3 the Jacobian is block-circulant; the Fourier mode q = 0, 1, 2
(delta_j ~ exp(2 pi i q j / 3)) gives a 2x2 block in (delta rho, delta phi),
whose eigenvalues are expanded to first order in eps = a / R.
"""

import sympy as sp

K, eps = sp.symbols("K epsilon", positive=True)


def pair_terms(phi):
    c, s = sp.cos(phi), sp.sin(phi)
    X = 2 * sp.sin(phi / 2) / eps
    k = sp.Rational(3, 4) / X
    return {
        "rr_self": k * s * (1 - 3 * c) / (4 * (1 - c)),
        "rp_self": -k * 3 * (1 - c) / 4,
        "rr_other": k * ((5 - 3 * c) * s / (4 * (1 - c)) + K * (1 - 3 * c) / 2),
        "rp_other": k * 3 * (1 - c) / 4,
        "pr_self": -k * 3 * (1 + 3 * c) / 4,
        "pp_self": k * (7 - 3 * c) * s / (4 * (1 - c)),
        "pr_other": -k * ((1 + 3 * c) / 4 + K * 3 * s / 2),
        "pp_other": -k * (7 - 3 * c) * s / (4 * (1 - c)),
    }


n = 3
lams = []
for q in range(n):
    block = sp.Matrix([[-K, 0], [-1, 0]])
    for m in range(1, n):
        t = pair_terms(2 * sp.pi * m / n)
        w = sp.exp(2 * sp.pi * sp.I * q * m / n)
        block += sp.Matrix([[t["rr_self"] + t["rr_other"] * w, t["rp_self"] + t["rp_other"] * w],
                            [t["pr_self"] + t["pr_other"] * w, t["pp_self"] + t["pp_other"] * w]])
    block = sp.simplify(block)
    for lam in block.eigenvals():
        first = sp.simplify(sp.series(lam, eps, 0, 2).removeO())
        lams.append(first)
        print(f"q = {q}: lambda = {sp.nsimplify(sp.expand(first))}")
