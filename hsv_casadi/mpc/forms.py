"""The model in the forms MPC tools take: acados fields, do-mpc right-hand sides, a Function.

None of these needs the tool installed:

* :func:`acados_model` returns an :class:`AcadosFields` whose attributes are named as
  ``acados_template.AcadosModel``'s (``x``, ``u``, ``p``, ``xdot``, ``f_expl_expr``,
  ``f_impl_expr``, ``con_h_expr``, ``name``); copy them over with
  ``for k, v in fields.as_dict().items(): setattr(acados_model, k, v)``;
* :func:`dompc_rhs` returns ``{state name: expression}`` in a do-mpc model's own symbols,
  for ``model.set_rhs(name, expr)``; :func:`dompc_model` builds the whole
  ``do_mpc.model.Model`` (needs the ``mpc`` extra);
* :func:`rhs_function` is ``f`` itself, the Function rockit and ``casadi.Opti`` take
  (``opti.subject_to(X[:, k+1] == F(X[:, k], U[:, k], p))``).

The expressions are SX, the model's equations (63)-(66) and (72) (docs/model/04-dynamics.md);
``con_h_expr`` is the validity margins of ``model.constraints`` (>= 0 where the model is valid,
docs/conventions.md, "Validity").
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import casadi as ca

from hsv_casadi.model.params import parameter_vector
from hsv_casadi.model.vehicle import CONTROL_UNITS, CONTROLS, STATE_UNITS, STATES, VehicleModel

if TYPE_CHECKING:
    import do_mpc


@dataclass(frozen=True, eq=False)
class AcadosFields:
    """The fields of an acados ``AcadosModel`` for the vehicle (SX, explicit and implicit)."""

    name: str
    x: ca.SX
    u: ca.SX
    p: ca.SX
    xdot: ca.SX  #: the symbols of the state derivatives (implicit form)
    f_expl_expr: ca.SX  #: f(x, u, p)
    f_impl_expr: ca.SX  #: xdot - f(x, u, p)
    con_h_expr: ca.SX  #: validity margins, >= 0 where valid (set lh = 0, uh = large)
    state_names: tuple[str, ...]
    state_units: tuple[str, ...]
    input_names: tuple[str, ...]
    input_units: tuple[str, ...]
    p_names: tuple[str, ...]
    constraint_names: tuple[str, ...]  #: the rows of ``con_h_expr``

    def as_dict(self) -> dict[str, str | ca.SX]:
        """The acados attribute names and values only."""
        keys = ("name", "x", "u", "p", "xdot", "f_expl_expr", "f_impl_expr", "con_h_expr")
        return {k: getattr(self, k) for k in keys}


def symbols(model: VehicleModel) -> tuple[ca.SX, ca.SX, ca.SX]:
    """Fresh SX symbols x (7), u (3), p of the model, each entry named (``x_alpha``, ...)."""
    x = ca.vertcat(*(ca.SX.sym(n) for n in STATES))
    u = ca.vertcat(*(ca.SX.sym(n) for n in CONTROLS))
    p = ca.vertcat(*(ca.SX.sym(n) for n in model.p_names))
    return x, u, p


def acados_model(model: VehicleModel, name: str = "hsv") -> AcadosFields:
    """The acados fields of the model (usable without acados installed)."""
    x, u, p = symbols(model)
    xdot = ca.vertcat(*(ca.SX.sym(f"{n}_dot") for n in STATES))
    f_expl = model.f(x, u, p)
    return AcadosFields(name, x, u, p, xdot, f_expl, xdot - f_expl, model.constraints(x, u, p),
                        STATES, STATE_UNITS, CONTROLS, CONTROL_UNITS, model.p_names, model.constraint_names)


def dompc_rhs(model: VehicleModel, x: ca.SX, u: ca.SX, p: ca.SX | ca.DM) -> dict[str, ca.SX]:
    """``{state name: rhs expression}`` of f at the given symbols (do-mpc ``set_rhs``)."""
    xdot = model.f(x, u, p)
    return {n: xdot[i] for i, n in enumerate(STATES)}


def dompc_model(model: VehicleModel, params: Mapping[str, float] | None = None) -> do_mpc.model.Model:
    """A ``do_mpc.model.Model`` of the vehicle, set up: states and inputs by name, p as
    constants (``params`` by name, the others ``model.default_p()``), the validity margins as
    the expression ``margins`` (needs the ``mpc`` extra: ``pip install 'hsv-casadi[mpc]'``)."""
    try:
        import do_mpc
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("do-mpc is needed: pip install 'hsv-casadi[mpc]'") from exc

    m = do_mpc.model.Model("continuous", "SX")
    x = ca.vertcat(*(m.set_variable("_x", n) for n in STATES))
    u = ca.vertcat(*(m.set_variable("_u", n) for n in CONTROLS))
    p = ca.DM(parameter_vector(model, params))
    for n, e in dompc_rhs(model, x, u, p).items():
        m.set_rhs(n, e)
    m.set_expression("margins", model.constraints(x, u, p))
    m.setup()
    return m


def rhs_function(model: VehicleModel) -> ca.Function:
    """``f(x, u, p) -> xdot``, the Function rockit and Opti take."""
    return model.f
