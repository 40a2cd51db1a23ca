"""Pure quasi-one-dimensional gas-dynamic relations, CasADi-safe (SX, MX or float).

Isentropic area-Mach function and its supersonic inversion (paper Eqs. 17, 23) and the
Rayleigh-line (constant-area heat addition) relation and its closed-form supersonic root
(Eqs. 20-22). Every function takes and returns values that casadi operations accept, so
the same kernel serves numbers and symbols (STYLE habit 1).

Why unrolled Newton and not ``casadi.rootfinder``: the graph must stay pure SX so that it
maps over many points and code-generates; casadi's ``newton``/``kinsol`` rootfinders cannot
be code-generated, and one that fails inside a map raises for the whole map or silently
returns an iterate (CONVENTIONS.md).
"""

from __future__ import annotations

import casadi as ca

#: Newton steps of the area-Mach inversion. From the large-M asymptotic start the iteration
#: decreases monotonically onto the supersonic root; 18 steps reach machine precision for
#: roots M >= 1.01 (10 suffice at 1.05, 5 at M >= 3), tested in tests/test_gasdynamics.py.
AREA_MACH_NEWTON_STEPS = 18

#: Iterates of the inversion never go below this; it keeps the graph finite where no
#: supersonic root exists (the validity margins report that case, they do not rely on it).
_M_FLOOR = 1.0 + 1e-9


def area_ratio(M, gamma):
    """Isentropic area function A/A* (Eq. 17 written with A* constant).

    A(M) = (1/M) [2/(gamma+1) (1 + k M^2)]^((gamma+1)/(2(gamma-1))), k = (gamma-1)/2.
    """
    k = 0.5 * (gamma - 1.0)
    e = (gamma + 1.0) / (2.0 * (gamma - 1.0))
    return (2.0 / (gamma + 1.0) * (1.0 + k * M**2)) ** e / M


def supersonic_mach_from_area_ratio(target, gamma, steps: int = AREA_MACH_NEWTON_STEPS):
    """Supersonic root M > 1 of A(M) = target (>= 1), by unrolled Newton steps.

    Start: the large-M asymptote M0 = (target/C)^((gamma-1)/2),
    C = [(gamma-1)/(gamma+1)]^((gamma+1)/(2(gamma-1))), which lies above the root; A is
    convex and increasing for M > 1, so Newton decreases monotonically onto the root and
    cannot reach the subsonic branch. d ln A/dM = (M^2 - 1) / (M (1 + k M^2)).

    Where ``target < 1`` (no supersonic root: diffuser unstart) the iterate stops at the
    floor 1 + 1e-9 instead of producing NaN; callers check ``target - 1`` as a margin.
    Returns ``(M, residual)`` with residual = A(M)/target - 1.
    """
    k = 0.5 * (gamma - 1.0)
    e = (gamma + 1.0) / (2.0 * (gamma - 1.0))
    C = ((gamma - 1.0) / (gamma + 1.0)) ** e
    t = ca.fmax(target, 1.0 + 1e-12)
    M = (t / C) ** (0.5 * (gamma - 1.0))
    for _ in range(steps):
        A = area_ratio(M, gamma)
        dA = A * (M**2 - 1.0) / (M * (1.0 + k * M**2))
        M = ca.fmax(M - (A - t) / dA, _M_FLOOR)
    return M, area_ratio(M, gamma) / target - 1.0


def rayleigh_G(M, gamma):
    """Rayleigh function G(M) = M^2 (1 + k M^2) / (1 + gamma M^2)^2 (02-engine section 6)."""
    k = 0.5 * (gamma - 1.0)
    return M**2 * (1.0 + k * M**2) / (1.0 + gamma * M**2) ** 2


def rayleigh_choke_value(gamma):
    """G(1) = 1 / (2 (gamma + 1)): the largest G a supersonic Rayleigh flow can reach."""
    return 1.0 / (2.0 * (gamma + 1.0))


def supersonic_mach_from_rayleigh(c, gamma):
    """Supersonic root of G(M3) = c (Eq. 20), closed form.

    G(M) = c is a quadratic in x = M^2: (k - c gamma^2) x^2 + (1 - 2 c gamma) x - c = 0, whose
    supersonic root is M^2 = 2c / [(1 - 2 gamma c) - sqrt(1 - 2 (gamma + 1) c)].
    Where c > G(1) the combustor is thermally choked and there is no supersonic root; the
    discriminant is floored at a tiny positive value (not 0, whose square root has an
    infinite derivative that AD would turn into NaN) so the graph stays finite (M3 -> 1
    there); callers check the margin G(1) - c.
    """
    c = ca.fmin(c, rayleigh_choke_value(gamma))
    disc = ca.fmax(1.0 - 2.0 * (gamma + 1.0) * c, 1e-16)
    return ca.sqrt(2.0 * c / ((1.0 - 2.0 * gamma * c) - ca.sqrt(disc)))


def isentropic_ratio(M_from, M_to, gamma):
    """Static temperature ratio T_to/T_from = (1 + k M_from^2) / (1 + k M_to^2) at constant T_t."""
    k = 0.5 * (gamma - 1.0)
    return (1.0 + k * M_from**2) / (1.0 + k * M_to**2)
