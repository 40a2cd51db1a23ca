"""Why a trim failed, in physical terms, from the best point the solvers found.

The feasibility phase returns the valid point closest to trim (every validity constraint
held, the force conditions least-squares); its active constraints and remaining force
imbalance name the physics that stops the trim: the combustor choking before thrust
balances drag, an unstarted or subsonic inlet, lift that cannot carry the weight, ...
"""

from __future__ import annotations

from hsv_casadi.flight import FlightCondition
from hsv_casadi.parameters import Vehicle
from hsv_casadi.trim.nlp import TRIM_CONSTRAINTS
from hsv_casadi.trim.spec import TrimSpec, describe_fixed
from hsv_casadi.trim.status import TrimStatus

#: Max-norm of the scaled model residual below which a trim is converged (docs/conventions.md).
RESIDUAL_TOLERANCE = 1e-9


PHYSICAL = {
    "combustor_unchoked": "the combustor chokes (M3 at 1 + margin)",
    "diffuser_started": "the diffuser would unstart (M2 at 1 + margin)",
    "inlet_supersonic": "the engine-inlet flow is at Mach 1",
    "plume_underexpanded": "the exhaust is over-expanded (Pe/P_inf at its limit: Pe < P_inf beyond it)",
    "forebody_compression": "the fore-body flow deflection reaches its minimum (Newtonian compression limit)",
    "forebody_below_normal": "the fore-body flow deflection reaches 90 deg",
    "control_surface_compression": "the control surface reaches zero flow deflection (alpha + delta, Newtonian "
                                   "limit)",
    "delta_min": "the control surface is at its lower limit",
    "delta_max": "the control surface is at its upper limit",
    "T0_max": "the combustor heat addition T0 is at its maximum",
    "T0_min": "the combustor heat addition T0 is at zero",
    "A_D_min": "the diffuser area ratio is at its lower limit",
    "A_D_max": "the diffuser area ratio is at its upper limit",
    "alpha_min": "alpha is at its lower limit",
    "alpha_max": "alpha is at its upper limit",
    "eta_min": "the elastic deflection is at its limit",
    "eta_max": "the elastic deflection is at its limit",
}


def imbalances(residual: dict[str, float]) -> list[str]:
    """The unbalanced equations of the best point, in physical terms (the larger ones first)."""
    words = {
        "u_dot": ("thrust exceeds drag", "thrust falls short of drag"),
        "alpha_dot": ("lift falls short of weight", "lift exceeds weight"),
        "q_dot": ("a nose-up pitching moment remains", "a nose-down pitching moment remains"),
        "eta_ddot": ("the elastic mode is not in equilibrium",) * 2,
        "eta_dot": ("the elastic mode is moving",) * 2,
        "theta_dot": ("the pitch rate misses its target",) * 2,
        "h_dot": ("the climb rate misses its target",) * 2,
        "speed": ("the speed misses the flight condition",) * 2,
    }
    big = [k for k, v in residual.items() if abs(v) > RESIDUAL_TOLERANCE]
    if not big:
        return []
    top = max(abs(residual[k]) for k in big)
    big = sorted((k for k in big if abs(residual[k]) >= 0.1 * top), key=lambda k: -abs(residual[k]))
    return [f"{words[k][0 if residual[k] > 0 else 1]} ({k} residual {residual[k]:.3g}, scaled)" for k in big]


def diagnose(vehicle: Vehicle, condition: FlightCondition, spec: TrimSpec, residual: dict[str, float],
             margins: dict[str, float], checks: dict[str, float], active: tuple[str, ...],
             solver_status: str) -> tuple[TrimStatus, str]:
    """A failure kind and a reason in physical terms from the best point found (the
    feasibility phase's: the valid point closest to trim, if one exists).

    The dominant physics comes first: an inlet that is subsonic or cannot start the diffuser
    anywhere (low Mach), then a combustor that chokes before thrust balances drag, an
    over-expanded plume, lift that cannot carry the weight within the alpha limits (too little
    dynamic pressure), and only then the limits and imbalances that remain.
    """
    where = condition.describe()
    # validity constraints to IPOPT's tolerance; variable bounds to its bound relaxation
    violated = [k for k in TRIM_CONSTRAINTS if margins[k] < -1e-9]
    violated += [k for k in margins if k not in TRIM_CONSTRAINTS and margins[k] < -1e-6]
    drag_short = residual.get("u_dot", 0.0) < -RESIDUAL_TOLERANCE
    lift_short = residual.get("alpha_dot", 0.0) > RESIDUAL_TOLERANCE
    # lift the dominant shortfall: at the alpha limit, or (thin air) most of the weight uncarried
    lift_dominant = lift_short and residual["alpha_dot"] >= abs(residual.get("u_dot", 0.0)) and (
        "alpha_max" in active or residual["alpha_dot"] >= 0.5)
    limiting = [k for k in (*TRIM_CONSTRAINTS, *(k for k in margins if k not in TRIM_CONSTRAINTS)) if k in active]
    imbalance = imbalances(residual)
    blocking = set(limiting) | set(violated)
    if "inlet_supersonic" in blocking:
        kind = TrimStatus.INLET_SUBSONIC
        reason = (f"the engine-inlet flow is not supersonic at {where} (inlet M1 = {checks['inlet_mach']:.3f}): "
                  "the SCRAMjet model needs a supersonic inlet")
    elif "diffuser_started" in violated:
        kind = TrimStatus.DIFFUSER_UNSTART
        reason = (f"the inlet cannot start at {where}: the diffuser unstarts even at the largest area ratio "
                  f"A_D = {vehicle.limits.A_D_max:g} (it needs A_D > {checks['A_D_unstart']:.4f})")
    elif {"diffuser_started", "combustor_unchoked", "T0_min"} <= blocking:
        # the diffuser delivers the flow at its start limit and the combustor is already at its
        # choke limit with no heat added: any heat addition unstarts the inlet (low Mach)
        kind = TrimStatus.DIFFUSER_UNSTART
        reason = (f"the inlet cannot start at {where}: the diffuser exit is at its start limit "
                  f"(M2 = {1 + vehicle.limits.diffuser_margin:g}) and the combustor "
                  "chokes with no heat added (T0 = 0), so the SCRAMjet cannot run started "
                  f"(inlet M1 = {checks['inlet_mach']:.3f})")
    elif lift_dominant:
        kind = TrimStatus.LIFT_LIMIT
        at_alpha = "even at the largest angle of attack " if "alpha_max" in active else ""
        reason = (f"lift cannot balance the weight at {where}: {at_alpha}the dynamic pressure "
                  f"({condition.dynamic_pressure:.4g} psf) is too low")
    elif "combustor_unchoked" in limiting and drag_short:
        kind = TrimStatus.COMBUSTOR_CHOKED
        reason = f"the combustor chokes before thrust balances drag at {where}"
    elif "plume_underexpanded" in blocking:
        kind = TrimStatus.EXHAUST_OVER_EXPANDED
        reason = (f"the exhaust is over-expanded at {where} (Pe/P_inf = {checks['pressure_ratio']:.3f}; "
                  "the plume model needs Pe > P_inf)")
    elif "combustor_unchoked" in blocking:
        kind = TrimStatus.COMBUSTOR_CHOKED
        reason = f"the combustor chokes at {where} before the forces balance"
    elif "diffuser_started" in blocking:
        kind = TrimStatus.DIFFUSER_UNSTART
        reason = f"the diffuser would unstart at {where} before the forces balance"
    elif any(k.startswith("delta") for k in limiting):
        kind = TrimStatus.CONTROL_LIMIT
        reason = f"no {spec.mode} trim within the delta limits at {where}"
    elif limiting:
        kind = TrimStatus.LIMIT
        reason = f"no {spec.mode} trim at {where}: " + "; ".join(PHYSICAL.get(k, k) for k in limiting)
    elif imbalance:
        kind = TrimStatus.NO_BALANCE
        reason = f"no {spec.mode} trim at {where}: the forces cannot be balanced"
    else:
        kind = TrimStatus.NOT_CONVERGED
        reason = f"the solver found no {spec.mode} trim at {where} (IPOPT: {solver_status})"
    given = f"; with the fixed {describe_fixed(vehicle, condition, spec, spec.user_fixed)}" if spec.user_fixed else ""
    point = "the closest valid point" if not violated else "the best point found (it violates " + \
        ", ".join(violated) + ")"
    detail = f"; at {point} {'; '.join(imbalance)}" if imbalance else ""
    act = f"; active constraints: {', '.join(limiting)}" if limiting else ""
    return kind, reason + given + detail + act
