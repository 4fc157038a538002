"""Derive the linearised Oseen equations of a regular ring cluster (sympy).

Run: python docs/derivations/oseen_linearisation.py

Sphere 0 sits at angle 0, its partner j at angle Phi, both at r = R (rho = 1).
For the pair term of sphere j acting on sphere 0,

    g_rho = e_r0 . T(p0 - pj) F_j,      g_phi = e_phi0 . T(p0 - pj) F_j / rho_0,
    T(d) = 3 / (4 |d|) (1 + d d / |d|^2),  F_j = e_phi_j - K (rho_j - 1) e_r_j,

(units a = mu_t = F_phi = 1, time tau = t / R) the script prints the
derivatives with respect to (rho_0, phi_0, rho_j, phi_j) at rest, each
multiplied by X = |p0 - pj| = 2 R sin(Phi / 2), in terms of c = cos Phi and
s = sin Phi.  These are the coefficients implemented in
warp_vortex.analysis.linear_stability.oseen_jacobian.
"""

import sympy as sp

R, K, Phi = sp.symbols("R K Phi", positive=True)
r0, f0, rj, fj = sp.symbols("rho0 phi0 rhoj phij", real=True)


def er(f):
    return sp.Matrix([sp.cos(f), sp.sin(f)])


def ephi(f):
    return sp.Matrix([-sp.sin(f), sp.cos(f)])


p0 = R * r0 * er(f0)
pj = R * rj * er(Phi + fj)
d = p0 - pj
dist = sp.sqrt((d.T * d)[0])
T = sp.Rational(3, 4) / dist * (sp.eye(2) + d * d.T / dist**2)
F_j = ephi(Phi + fj) - K * (rj - 1) * er(Phi + fj)
g_rho = (er(f0).T * T * F_j)[0]
g_phi = (ephi(f0).T * T * F_j)[0] / r0
rest = {r0: 1, f0: 0, rj: 1, fj: 0}
X = 2 * R * sp.sin(Phi / 2)
c, s = sp.symbols("c s")

for name, g in (("g_rho", g_rho), ("g_phi", g_phi)):
    print(f"{name} at rest * X:", sp.simplify(sp.trigsimp(g.subs(rest) * X)))
    for var in (r0, f0, rj, fj):
        expr = sp.simplify(sp.diff(g, var).subs(rest) * X)
        expr = sp.simplify(expr.rewrite(sp.cos))
        # express in c = cos Phi, s = sin Phi
        expr = sp.simplify(sp.expand_trig(expr.subs(Phi, 2 * sp.Symbol("h"))).subs(sp.Symbol("h"), Phi / 2))
        print(f"  d{name}/d{var} * X =", sp.simplify(sp.trigsimp(expr)))
