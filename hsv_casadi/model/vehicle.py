"""Assemble the whole vehicle into named CasADi Functions, built once per vehicle.

``build_model(vehicle)`` (atmosphere freestream; ``freestream="fixed"`` for the paper's)
returns a :class:`VehicleModel` holding

* ``forces(z, u, fs, x_cg) -> aero, thrust, exhaust, total, stations, thrust_lbf_per_ft, checks``:
  the loads (X, Z, M, Q) split into aerodynamic, engine-thrust and exhaust-gas parts at
  z = [M_inf, alpha, q, eta, eta_dot], u = [delta, A_D, T0], fs = [P_inf, T_inf, a_inf]
  about the mass centre x_cg [ft aft of the nose] (the case's is ``vehicle.geometry.x_cg``);
* ``forces_jacobian(z, u, fs, x_cg)``: the algorithmic Jacobians of each part w.r.t. z and u,
  the paper's stability and control derivatives (Eqs. 14-16, 50-52, 58-62);
* ``f(x, u, p) -> xdot``: the nonlinear equations (63)-(66) and (72),
  x = [h, u, alpha, theta, q, eta, eta_dot];
* ``outputs(x, u, p)``: Mach, speed, dynamic pressure, freestream, loads, stations and
  validity checks at a state, for trim and reporting;
* ``constraints(x, u, p) -> g``: every validity margin of :mod:`hsv_casadi.model.limits`,
  >= 0 where the model is valid.

``f`` is a pure, smooth graph, and it is physics only where ``constraints`` >= 0: outside,
it still returns numbers (an unstarted diffuser, a choked combustor, an over-expanded plume
are not modelled), so a trim, a sweep or an MPC must keep ``constraints`` >= 0 as
constraints (docs/conventions.md, "Validity"). The model also carries the case's variable
bounds (``bounds``) and variable scales (``variable_scales``) as data.

Freestream modes (:class:`~hsv_casadi.flight.FreestreamMode`, docs/conventions.md §2):
``FIXED`` takes P_inf, T_inf, a_inf in p (the paper's way; altitude does not enter f),
``ATMOSPHERE`` takes them from the US 1976 standard atmosphere at the altitude state h
inside the graph. In both, p goes on with the vehicle parameters :data:`VEHICLE_P` (mass,
Iyy, x_cg, omega, zeta, m_bar: what a sweep or a Monte Carlo varies, the case's values by
default) and ends with the force scales :data:`FORCE_SCALES` (k_aero, k_thrust, k_exhaust:
uncertainty factors on the loads), default 1. The graph holds no value of these: two vehicles
that differ only in them have the same graph, and so share one compiled library
(docs/conventions.md §2).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field
from typing import Any, TypeVar, cast

import casadi as ca
import numpy as np

from hsv_casadi.atmosphere import us1976
from hsv_casadi.errors import FreestreamModeError, InputError, PhysicsError
from hsv_casadi.flight import FreestreamMode
from hsv_casadi.model.aero import inlet_conditions, region1_loads
from hsv_casadi.model.dynamics import rigid_body_rates, speed_from_state
from hsv_casadi.model.engine import engine_chain, thrust_loads
from hsv_casadi.model.gasdynamics import area_ratio, rayleigh_choke_value, rayleigh_G
from hsv_casadi.model.limits import (
    CONSTRAINT_TABLE,
    CONSTRAINTS,
    FIXED_FREESTREAM_CONSTRAINTS,
    VARIABLE_SCALES,
    constraint_margins,
    variable_bounds,
)
from hsv_casadi.model.nozzle import exhaust_loads
from hsv_casadi.model.structure import elastic_acceleration
from hsv_casadi.names import FORCE_SCALES, VEHICLE_PARAMETERS
from hsv_casadi.parameters import EvaluationPoint, Vehicle, case_hash, vehicle_value
from hsv_casadi.threads import LOCK, serialized

STATES = ("h", "u", "alpha", "theta", "q", "eta", "eta_dot")
#: eta is the dimensionless generalized coordinate of the bending mode: the ramps' slopes change
#: by dtau1*eta and dtau2*eta (pi/180 rad per unit for the paper's case, so one unit is 1 deg).
#: Table 5 treats it like an angle in rad when it quotes derivatives "per deg".
STATE_UNITS = ("ft", "ft/s", "rad", "rad", "rad/s", "-", "1/s")
CONTROLS = ("delta", "A_D", "T0")
CONTROL_UNITS = ("rad", "-", "R")
LOADS = ("X", "Z", "M", "Q")
LOAD_UNITS = ("lb/ft", "lb/ft", "ft*lb/ft", "ft*lb/ft")
PARTS = ("aero", "thrust", "exhaust")
FREESTREAM = ("P_inf", "T_inf", "a_inf")
#: The vehicle parameters in every model's p, after the freestream (fixed mode) and before the
#: force scales: inputs of the graph, not constants compiled into it.
VEHICLE_P = tuple(VEHICLE_PARAMETERS)
STATIONS = ("M1", "P1", "T1", "M2", "P2", "T2", "M3", "P3", "T3", "Me", "Pe", "Te")
CHECKS = (
    "theta_L",  # inlet flow deflection [rad], > 0 for Newtonian compression
    "diffuser_start_margin",  # A_D A(M1) - 1 > 0
    "A_D_unstart",  # the A_D below which the diffuser unstarts, 1/A(M1)
    "choke_margin",  # 1 - c/G(1) > 0
    "T0_choke",  # the T0 [R] at which the combustor chokes at this diffuser exit
    "pressure_ratio",  # Pe/P_inf, > 1 for the under-expanded plume of Eq. 53
    "diffuser_residual",  # Newton residuals of the area-Mach inversions
    "nozzle_residual",
    "plate_deflection",  # alpha + delta [rad], > 0 for Newtonian compression on the control surface
    "inlet_mach",  # M1, > 1 for the SCRAMjet
)

#: Largest |residual| of an area-Mach inversion accepted as converged.
INVERSION_TOLERANCE = 1e-12
_D = TypeVar("_D")


def _loads(z: ca.SX, u: ca.SX, fs: ca.SX, x_cg: ca.SX, vehicle: Vehicle
           ) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX, ca.SX, ca.SX]:
    """Symbolic loads, stations and checks at z, u, fs about the mass centre x_cg.

    The physics of docs/model/01-geometry-aero.md to docs/model/03-external-nozzle.md.
    """
    geo, el, gas, eng = vehicle.geometry, vehicle.elastic, vehicle.gas, vehicle.engine
    mach, alpha, q, eta, eta_dot = (z[i] for i in range(5))
    delta, A_D, T0 = u[0], u[1], u[2]
    P_inf, T_inf, a_inf = fs[0], fs[1], fs[2]
    V = mach * a_inf

    aero = region1_loads(mach, V, alpha, q, eta, eta_dot, delta, P_inf, geo, el, gas, x_cg=x_cg)
    theta_L, M1, P1, T1 = inlet_conditions(mach, V, alpha, q, eta, P_inf, T_inf, geo, el, gas, x_cg=x_cg)
    e = engine_chain(M1, P1, T1, A_D, T0, P_inf, eng, gas)
    thrust = thrust_loads(e.thrust, geo.height - geo.z_cg)
    exhaust = exhaust_loads(e.Pe, P_inf, eta, geo, el, x_cg=x_cg)

    g = gas.gamma
    c2 = 1.0 + g * e.M2**2
    T0_choke = (rayleigh_choke_value(g) - rayleigh_G(e.M2, g)) * e.T2 * c2**2 / e.M2**2
    stations = ca.vertcat(M1, P1, T1, e.M2, e.P2, e.T2, e.M3, e.P3, e.T3, e.Me, e.Pe, e.Te)
    checks = ca.vertcat(
        theta_L, e.diffuser_start_margin, 1.0 / area_ratio(M1, g), e.choke_margin, T0_choke,
        e.Pe / P_inf, e.diffuser_residual, e.nozzle_residual, alpha + delta, M1,
    )
    return ca.vertcat(*aero), ca.vertcat(*thrust), ca.vertcat(*exhaust), stations, e.thrust, checks


@dataclass(frozen=True, eq=False)
class VehicleModel:
    """The named Functions of one vehicle (see the module docstring). Build with build_model.

    ``f`` is valid only where ``constraints`` >= 0. ``bounds`` maps every state and control
    to its (lower, upper) limits and ``variable_scales`` to its typical magnitude, internal units.
    """

    vehicle: Vehicle
    freestream_mode: FreestreamMode
    forces: ca.Function
    forces_jacobian: ca.Function
    f: ca.Function
    outputs: ca.Function
    constraints: ca.Function
    p_names: tuple[str, ...]
    constraint_names: tuple[str, ...]
    bounds: dict[str, tuple[float, float]]
    variable_scales: dict[str, float]
    #: What ``build_model`` built the graph from: the case's content hash and the freestream mode
    #: (the key of :func:`hsv_casadi.model.shared.shared_graph`); empty for a model assembled
    #: otherwise, such as a ``dataclasses.replace`` copy, which may hold other Functions.
    graph_source: str = field(default="", init=False, repr=False, compare=False)

    @property
    def constraint_units(self) -> tuple[str, ...]:
        """The unit of each margin of ``constraints``."""
        return tuple(CONSTRAINT_TABLE[n][1] for n in self.constraint_names)

    @property
    def constraint_scales(self) -> tuple[float, ...]:
        """The typical magnitude of each margin (an optimiser divides by it)."""
        return tuple(CONSTRAINT_TABLE[n][2] for n in self.constraint_names)

    @property
    def constraint_definitions(self) -> dict[str, str]:
        return {n: CONSTRAINT_TABLE[n][0] for n in self.constraint_names}

    def default_p(self, P_inf: float | None = None, T_inf: float | None = None,
                  a_inf: float | None = None, force_scales: tuple[float, float, float] = (1.0, 1.0, 1.0)
                  ) -> np.ndarray:
        """The parameter vector p: freestream (fixed mode), the case's vehicle parameters
        (:data:`VEHICLE_P`), then the force scales (k_aero, k_thrust, k_exhaust)."""
        if self.freestream_mode is FreestreamMode.FIXED:
            fs = self.vehicle.nominal.freestream
            head = [fs.pressure if P_inf is None else P_inf,
                    fs.temperature if T_inf is None else T_inf,
                    fs.speed_of_sound if a_inf is None else a_inf]
        else:
            if P_inf is not None or T_inf is not None or a_inf is not None:
                raise FreestreamModeError("default_p: an atmosphere model takes P_inf, T_inf, a_inf from the "
                                          "altitude state; build_model(vehicle, freestream='fixed') takes them as p")
            head = []
        return np.array([*head, *vehicle_values(self.vehicle), *force_scales], dtype=float)

    def p_index(self, name: str) -> int:
        """Where ``name`` (a freestream value, a vehicle parameter or a force scale) sits in p."""
        try:
            return self.p_names.index(name)
        except ValueError:
            raise InputError(f"p: this model has no {name!r}; its p holds {', '.join(self.p_names)}",
                             argument="p") from None

    def evaluate(self, point: EvaluationPoint) -> Loads:
        """Loads, stations and checks at an evaluation point; raises PhysicsError where invalid."""
        z, u, fs = point_args(point)
        aero, thrust, exhaust, total, stations, th, checks = (
            np.asarray(v, dtype=float).ravel() for v in self.forces(z, u, fs, self.vehicle.geometry.x_cg))
        checks_d = dict(zip(CHECKS, checks, strict=True))
        check_validity(checks_d, point=point)
        return Loads(point, aero, thrust, exhaust, total, dict(zip(STATIONS, stations, strict=True)), float(th[0]),
                     checks_d)

    #: What is derived from this model and built once (see :meth:`derived`); not part of its
    #: equality, repr or pickle.
    _derived: dict[Hashable, Any] = field(default_factory=dict, init=False, repr=False, compare=False)

    def derived(self, key: Hashable, build: Callable[[], _D]) -> _D:
        """What ``build()`` returns, built the first time ``key`` is asked for and kept on this
        model for as long as it lives: its Jacobian Function, the trim's solver, RK4 steps,
        evaluators over generated C. ``key`` names the thing and whatever else it depends on
        (``("rk4_step", dt, substeps)``, the code-generation switch for compiled code).

        A pickled model travels without them (solvers and loaded libraries do not pickle) and
        builds its own on first use; so does a copy made with ``dataclasses.replace``.
        """
        try:
            return cast(_D, self._derived[key])
        except KeyError:
            with LOCK:  # built once, by one thread (graph construction is not reentrant)
                if key not in self._derived:
                    self._derived[key] = build()
                return cast(_D, self._derived[key])

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        del state["_derived"]
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self.__dict__["_derived"] = {}


@dataclass(frozen=True)
class Loads:
    """Loads at an evaluation point, internal units: rows X [lb/ft], Z [lb/ft], M, Q [ft*lb/ft]."""

    point: EvaluationPoint
    aero: np.ndarray
    thrust: np.ndarray
    exhaust: np.ndarray
    total: np.ndarray
    stations: dict[str, float]
    thrust_force: float  #: engine thrust Th [lb/ft]
    checks: dict[str, float]


def vehicle_values(vehicle: Vehicle) -> list[float]:
    """The vehicle's values of :data:`VEHICLE_P`, in that order (internal units)."""
    return [vehicle_value(vehicle, name) for name in VEHICLE_P]


def point_args(point: EvaluationPoint) -> tuple[list[float], list[float], list[float]]:
    """(z, u, fs) of the ``forces`` Functions at an evaluation point."""
    fs = point.freestream
    return (point.z, point.controls.as_list(), [fs.pressure, fs.temperature, fs.speed_of_sound])


def check_validity(checks: dict[str, float], *, point: EvaluationPoint | None = None) -> None:
    """Raise PhysicsError naming the first physical limit that ``checks`` violate.

    The model's own validity (the case's trim margins are the trim's business): 0 < theta_L
    < 90 deg and alpha + delta > 0 (Newtonian surfaces), supersonic inlet (M1 > 1, i.e.
    A(M1) > 1), started diffuser, unchoked combustor, Pe/P_inf > 1, converged inversions.
    """
    where = ""
    if point is not None:
        c = point.controls
        where = (f" at M = {point.freestream.mach:g}, alpha = {math.degrees(point.alpha):g} deg, "
                 f"A_D = {c.A_D:g}, T0 = {c.T0:g} R")
    if not 0.0 < checks["theta_L"] < math.pi / 2:
        raise PhysicsError(
            f"fore-body flow deflection theta_L = {math.degrees(checks['theta_L']):.3f} deg is outside (0, 90) deg"
            f"{where}: Newtonian compression (Eq. 7) needs the flow to impinge on the fore-body",
            limit="newtonian fore-body")
    if not checks["plate_deflection"] > 0.0:
        raise PhysicsError(
            f"control-surface flow deflection alpha + delta = {math.degrees(checks['plate_deflection']):.3f} deg is "
            f"not positive{where}: the Newtonian plate (Eqs. 10b-12b) needs the flow on its lower face",
            limit="newtonian control surface")
    if not checks["inlet_mach"] > 1.0:
        raise PhysicsError(f"the engine-inlet flow is not supersonic{where} (Eq. 9): the SCRAMjet needs M1 > 1",
                           limit="subsonic inlet")
    if not checks["diffuser_start_margin"] > 0.0:
        raise PhysicsError(
            f"diffuser unstart{where}: A_D A(M1) = {checks['diffuser_start_margin'] + 1:.4f} <= 1, so the "
            f"diffuser cannot pass the flow supersonically (needs A_D > {checks['A_D_unstart']:.4f})",
            limit="diffuser unstart")
    if not checks["choke_margin"] > 0.0:
        raise PhysicsError(
            f"combustor thermally choked{where}: the total-temperature rise exceeds the choking "
            f"limit T0* = {checks['T0_choke']:.1f} R at this diffuser exit (Eq. 20, G(M3) > G(1))",
            limit="combustor thermal choking")
    if not checks["pressure_ratio"] > 1.0:
        raise PhysicsError(
            f"over-expanded exhaust{where}: Pe/P_inf = {checks['pressure_ratio']:.4f} <= 1, but the plume "
            "model (Eq. 53) assumes an under-expanded exit",
            limit="over-expanded exhaust")
    worst = max(abs(checks["diffuser_residual"]), abs(checks["nozzle_residual"]))
    if not worst <= INVERSION_TOLERANCE:
        raise PhysicsError(
            f"area-Mach inversion did not converge{where} (relative residual {worst:.2e}): "
            "a Mach number is too close to 1", limit="area-Mach inversion")


@serialized
def build_model(vehicle: Vehicle, freestream: FreestreamMode | str = FreestreamMode.ATMOSPHERE) -> VehicleModel:
    """Build the vehicle's named Functions once.

    ``freestream``: :class:`FreestreamMode` ``ATMOSPHERE`` (``"atmosphere"``, the default: US
    1976 at the altitude state, for trims at an altitude, linearisation, sweeps and MPC) or
    ``FIXED`` (``"fixed"``: the paper's freestream as parameters, for Table 5 and Fig. 6).
    """
    try:
        mode = FreestreamMode(freestream)
    except ValueError:
        raise InputError(f"build_model(freestream={freestream!r}): use 'fixed' or 'atmosphere'") from None
    z = ca.SX.sym("z", 5)
    u = ca.SX.sym("u", 3)
    fs = ca.SX.sym("fs", 3)
    xc = ca.SX.sym("x_cg")
    aero, thrust, exhaust, stations, th, checks = _loads(z, u, fs, xc, vehicle)
    total = aero + thrust + exhaust
    # ca.cse shares common subexpressions (benchmarks/bench_graph.py counts what it saves)
    forces = ca.Function(
        "forces", [z, u, fs, xc], ca.cse([aero, thrust, exhaust, total, stations, th, checks]),
        ["z", "u", "fs", "x_cg"], ["aero", "thrust", "exhaust", "total", "stations", "thrust_lbf_per_ft", "checks"])
    jac_outputs = ca.cse([ca.jacobian(part, var) for part in (aero, thrust, exhaust) for var in (z, u)])
    forces_jacobian = ca.Function(
        "forces_jacobian", [z, u, fs, xc], jac_outputs, ["z", "u", "fs", "x_cg"],
        ["aero_z", "aero_u", "thrust_z", "thrust_u", "exhaust_z", "exhaust_u"])

    x = ca.SX.sym("x", 7)
    h, u_b, alpha, theta, q, eta, eta_dot = (x[i] for i in range(7))
    atmosphere = mode is FreestreamMode.ATMOSPHERE
    head: tuple[str, ...] = () if atmosphere else FREESTREAM
    p_names = (*head, *VEHICLE_P, *FORCE_SCALES)
    p = ca.SX.sym("p", len(p_names))
    named = dict(zip(p_names, ca.vertsplit(p), strict=True))
    if atmosphere:
        T_inf, P_inf, _rho, a_inf = us1976(h)
    else:
        P_inf, T_inf, a_inf = named["P_inf"], named["T_inf"], named["a_inf"]
    k = p[p.numel() - 3:]
    V = speed_from_state(u_b, alpha)
    mach = V / a_inf
    zx = ca.vertcat(mach, alpha, q, eta, eta_dot)
    fsx = ca.vertcat(P_inf, T_inf, a_inf)
    aero_x, thrust_x, exhaust_x, _total, stations_x, th_x, checks_x = forces(zx, u, fsx, named["x_cg"])
    loads = k[0] * aero_x + k[1] * thrust_x + k[2] * exhaust_x
    rb = rigid_body_rates(u_b, alpha, theta, q, loads[0], loads[1], loads[2], named["mass"], named["Iyy"],
                          vehicle.mass.g)
    eta_ddot = elastic_acceleration(eta, eta_dot, loads[3], named["omega"], named["zeta"], named["m_bar"])
    xdot = ca.vertcat(*rb, eta_dot, eta_ddot)
    f = ca.Function("f", [x, u, p], [ca.cse(xdot)], ["x", "u", "p"], ["xdot"])
    q_inf = 0.5 * vehicle.gas.gamma * mach**2 * P_inf
    outputs = ca.Function(
        "outputs", [x, u, p],
        ca.cse([mach, V, q_inf, fsx, k[0] * aero_x, k[1] * thrust_x, k[2] * exhaust_x, loads, stations_x,
                k[1] * th_x, checks_x]),
        ["x", "u", "p"],
        ["mach", "V", "q_inf", "fs", "aero", "thrust", "exhaust", "total", "stations", "thrust_lbf_per_ft",
         "checks"])
    checks_d = dict(zip(CHECKS, ca.vertsplit(checks_x), strict=True))
    names = CONSTRAINTS if atmosphere else FIXED_FREESTREAM_CONSTRAINTS
    g = ca.vertcat(*constraint_margins(checks_d, h, vehicle.limits, vehicle.gas.gamma, atmosphere=atmosphere))
    constraints = ca.Function("constraints", [x, u, p], [ca.cse(g)], ["x", "u", "p"], ["g"])
    model = VehicleModel(vehicle, mode, forces, forces_jacobian, f, outputs, constraints, p_names, names,
                         variable_bounds(vehicle.limits, atmosphere=atmosphere), dict(VARIABLE_SCALES))
    object.__setattr__(model, "graph_source", f"{case_hash(vehicle)} {mode.value}")
    return model
