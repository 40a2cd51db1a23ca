"""Pure quasi-one-dimensional gas-dynamic relations, CasADi-safe (SX, MX or float).

Isentropic area-Mach function and its supersonic inversion (paper Eqs. 17, 23) and the
Rayleigh-line (constant-area heat addition) relation and its closed-form supersonic root
(Eqs. 20-22). Every function takes and returns values that casadi operations accept, so
the same kernel serves numbers and symbols (STYLE habit 1).

Why unrolled Newton and not ``casadi.rootfinder``: the graph must stay pure SX so that it
maps over many points and code-generates; casadi's ``newton``/``kinsol`` rootfinders cannot
be code-generated, and one that fails inside a map raises for the whole map or silently
returns an iterate (docs/conventions.md §1).
"""

from __future__ import annotations

from typing import Any

import casadi as ca

#: Newton steps of the area-Mach inversion taken on the log-area residual from the explicit
#: start, with their derivatives cut (see ``supersonic_mach_from_area_ratio``). From the start
#: (relative error < 0.2 in ln M^2 over the envelope) two steps leave < 2e-6.
AREA_MACH_WARMUP_STEPS = 2
#: Differentiated Newton steps on A(M) - target after the warm-up. Two: the first brings the
#: iterate to machine precision, the second makes first and second derivatives exact (the
#: trim differentiates twice). Tested in tests/test_gasdynamics.py.
AREA_MACH_NEWTON_STEPS = 2

#: The warm-up iterate is rounded down to a multiple of 2^-40 (exact in binary for M < 8192)
#: by ``floor``, whose derivative is zero: the steps before it cost no Jacobian work.
_QUANTUM = 2.0**40
#: The warm-up iterate never goes below this; it keeps the graph finite where no supersonic
#: root exists (the validity margins report that case, they do not rely on it).
_M_FLOOR = 1.0 + 1e-9
#: kappa * beta of the residual H = sqrt(F (F + kappa)) (``_log_area_warmup``): the crossover
#: between its near-sonic and hypersonic linear regimes, chosen for the fewest steps.
_KAPPA_BETA = 3.0


def area_ratio(M: Any, gamma: Any) -> Any:
    """Isentropic area function A/A* (Eq. 17 written with A* constant).

    A(M) = (1/M) [2/(gamma+1) (1 + k M^2)]^((gamma+1)/(2(gamma-1))), k = (gamma-1)/2.
    """
    k = 0.5 * (gamma - 1.0)
    e = (gamma + 1.0) / (2.0 * (gamma - 1.0))
    return (2.0 / (gamma + 1.0) * (1.0 + k * M**2)) ** e / M


def _log_area_warmup(t: Any, gamma: Any, steps: int) -> Any:
    """u = ln M^2 near the supersonic root of A(M) = t (t >= 1): explicit start, Newton steps.

    With N = M^2 - 1 = expm1(u) and beta = (gamma-1)/(gamma+1), 2 ln A = F(u) =
    log1p(beta N)/beta - u: F ~ (1-beta) u^2 / 2 near M = 1 and F ~ (1/beta - 1) u + ln(beta)/beta
    for large M. The residual H(u) = sqrt(F (F + kappa)) is linear in u at both ends, so
    Newton on H(u) = H(2 ln t) converges fast everywhere, and each end gives an explicit
    start: u_s = H*/sqrt(kappa (1-beta)/2), u_l = (gamma-1)/2 (2 ln t - ln(beta)/beta). Both
    lie above the root; their soft minimum u_s u_l / sqrt(u_s^2 + u_l^2) is within 20 % of
    it for roots M in 1.01..25, gamma in 1.2..5/3. H' = F' (2F + kappa) / (2H),
    F' = (1-beta) N / (1 + beta N). The iterates stay positive (tested down to t = 1).
    """
    b = (gamma - 1.0) / (gamma + 1.0)
    kappa = _KAPPA_BETA / b
    F_star = 2.0 * ca.log(t)
    H_star = ca.sqrt(F_star * (F_star + kappa))
    u_s = H_star * ca.sqrt((gamma + 1.0) / kappa)
    u_l = (F_star - ca.log(b) / b) * (0.5 * (gamma - 1.0))
    u = u_s * u_l / ca.sqrt(u_s**2 + u_l**2)
    for _ in range(steps):
        N = ca.expm1(u)
        bN = b * N
        F = ca.log1p(bN) / b - u
        FK = F + kappa
        H = ca.sqrt(F * FK)
        u = u - (H - H_star) * H / ((0.5 * (1.0 - b)) * N / (1.0 + bN) * (F + FK))
    return u


def supersonic_mach_from_area_ratio(target: Any, gamma: Any, steps: int = AREA_MACH_NEWTON_STEPS,
                                    warmup: int = AREA_MACH_WARMUP_STEPS) -> tuple[Any, Any]:
    """Supersonic root M > 1 of A(M) = target (>= 1): explicit start, then unrolled Newton.

    1. ``warmup`` Newton steps in u = ln M^2 on a residual linear at both ends of the
       envelope, from an explicit start (``_log_area_warmup``): M to ~1e-6.
    2. The warm-up M is rounded down to a multiple of 2^-40 with ``floor``. That changes the
       value by less than the warm-up error, but its derivative is zero, so AD does not go
       back through the start and the warm-up: their tangents drop out of every Jacobian.
    3. ``steps`` Newton steps on A(M) = target (d ln A/dM = (M^2 - 1) / (M (1 + k M^2))),
       which carry all the derivatives. A is convex and increasing for M > 1, so from a
       start below the root the first step lands above it and the rest decrease onto it.
       After two steps the value is at machine precision and its first and second
       derivatives are those of the implicit function theorem (the frozen start's error is
       squared by each step, and so is the error of the derivatives).

    Pure SX: no branches and no rootfinder, so it maps and code-generates.
    Where ``target < 1`` (no supersonic root: diffuser unstart) the iteration solves for
    1 + 1e-12 and stays near M = 1 instead of producing NaN; callers check ``target - 1``
    as a margin. Returns ``(M, residual)`` with residual = A(M)/target - 1.
    """
    k = 0.5 * (gamma - 1.0)
    t = ca.fmax(target, 1.0 + 1e-12)
    u = _log_area_warmup(t, gamma, warmup)
    M = ca.fmax(ca.floor(ca.exp(0.5 * u) * _QUANTUM) / _QUANTUM, _M_FLOOR)
    for _ in range(steps):
        M2 = M**2
        q = 1.0 + k * M2
        A = (2.0 / (gamma + 1.0) * q) ** ((gamma + 1.0) / (2.0 * (gamma - 1.0))) / M
        M = M - (A - t) * (M * q) / (A * (M2 - 1.0))
    return M, area_ratio(M, gamma) / target - 1.0


def rayleigh_G(M: Any, gamma: Any) -> Any:
    """Rayleigh function G(M) = M^2 (1 + k M^2) / (1 + gamma M^2)^2 (02-engine section 6)."""
    k = 0.5 * (gamma - 1.0)
    return M**2 * (1.0 + k * M**2) / (1.0 + gamma * M**2) ** 2


def rayleigh_choke_value(gamma: Any) -> Any:
    """G(1) = 1 / (2 (gamma + 1)): the largest G a supersonic Rayleigh flow can reach."""
    return 1.0 / (2.0 * (gamma + 1.0))


def supersonic_mach_from_rayleigh(c: Any, gamma: Any) -> Any:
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


def isentropic_ratio(M_from: Any, M_to: Any, gamma: Any) -> Any:
    """Static temperature ratio T_to/T_from = (1 + k M_from^2) / (1 + k M_to^2) at constant T_t."""
    k = 0.5 * (gamma - 1.0)
    return (1.0 + k * M_from**2) / (1.0 + k * M_to**2)
