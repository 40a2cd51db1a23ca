"""Named output Functions y(x, u, p) for path constraints and cost terms of an MPC.

``output_functions(model)`` returns one named, scalar-valued (or vector-valued, for the
margins) CasADi Function per physical quantity, all of the same signature ``(x, u, p)`` as
``model.f``, so a tool can put ``y(x_k, u_k, p) <= y_max`` in its OCP:

==================  ============================================================  ===========
name                quantity                                                      unit
==================  ============================================================  ===========
``alpha``           angle of attack (the state)                                   rad
``q``               pitch rate (the state)                                        rad/s
``load_factor``     rigid-body normal load factor at a body station, Eqs. (65)-(66)  g
``thrust``          engine thrust Th (times k_thrust), Eq. (50)                  lb/ft
``dynamic_pressure`` gamma M^2 P_inf / 2 with the vehicle's gamma                 psf
``mach``            free-stream Mach number V / a_inf                             -
``margins``         every validity margin of ``model.constraints`` (>= 0 valid)   see below
==================  ============================================================  ===========

The load factor at a station ``x_s`` [ft] forward of the mass centre is
``n = (-Z/m + q_dot x_s) / g`` (body z down, so n = 1 in level flight, positive nose up;
q_dot = M / Iyy from Eq. (66)); the elastic mode's own acceleration is not included.
The margins carry the units of ``model.constraint_units``
(docs/conventions.md, "Validity").
"""

from __future__ import annotations

import casadi as ca

from hsv_casadi.errors import InputError
from hsv_casadi.model.vehicle import VehicleModel

#: name -> unit of each output Function of :func:`output_functions`
OUTPUT_UNITS = {
    "alpha": "rad", "q": "rad/s", "load_factor": "g", "thrust": "lb/ft", "dynamic_pressure": "psf",
    "mach": "-", "margins": "see model.constraint_units",
}


def output_functions(model: VehicleModel, station_ft: float = 0.0) -> dict[str, ca.Function]:
    """The named output Functions of :data:`OUTPUT_UNITS` (``load_factor`` at ``station_ft``
    forward of the mass centre, default the mass centre itself)."""
    f = model.f
    x = ca.SX.sym("x", f.size1_in(0))
    u = ca.SX.sym("u", f.size1_in(1))
    p = ca.SX.sym("p", f.size1_in(2))
    out = model.outputs(x=x, u=u, p=p)
    m, Iyy = p[model.p_index("mass")], p[model.p_index("Iyy")]  # the plant's, entries of p
    total = out["total"]
    q_dot = total[2] / Iyy
    n = (-total[1] / m + q_dot * float(station_ft)) / model.vehicle.mass.g
    exprs = {
        "alpha": x[2], "q": x[4], "load_factor": n, "thrust": out["thrust_lbf_per_ft"],
        "dynamic_pressure": out["q_inf"], "mach": out["mach"], "margins": model.constraints(x, u, p),
    }
    return {name: ca.Function(name, [x, u, p], [ca.cse(e)], ["x", "u", "p"], [name]) for name, e in exprs.items()}


def output_function(model: VehicleModel, names: tuple[str, ...] = ("alpha", "q", "load_factor", "thrust",
                                                                      "dynamic_pressure", "mach", "margins"),
                    station_ft: float = 0.0) -> ca.Function:
    """One Function ``y(x, u, p)`` with the named outputs stacked, in the order given."""
    fns = output_functions(model, station_ft)
    unknown = [n for n in names if n not in fns]
    if unknown:
        raise InputError(f"unknown output {unknown[0]!r}; the outputs are {', '.join(fns)}", argument="names")
    f = model.f
    x = ca.SX.sym("x", f.size1_in(0))
    u = ca.SX.sym("u", f.size1_in(1))
    p = ca.SX.sym("p", f.size1_in(2))
    return ca.Function("y", [x, u, p], [ca.cse(ca.vertcat(*(fns[n](x, u, p) for n in names)))],
                       ["x", "u", "p"], ["y"])


def output_names(model: VehicleModel, names: tuple[str, ...]) -> tuple[str, ...]:
    """The row names of :func:`output_function` (each margin by its own name)."""
    rows: list[str] = []
    for n in names:
        rows.extend(model.constraint_names if n == "margins" else (n,))
    return tuple(rows)
