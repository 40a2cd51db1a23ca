"""Frozen, validated vehicle parameters (internal units: ft, s, slug, lbf, R, rad, per ft width).

Symbols are those of Chavez & Schmidt (1994); see ``Geometry`` for the body axes.
Each dataclass validates itself on construction and raises :class:`ParameterError`
naming the field, the value and the allowed range.  Variants are made with
``dataclasses.replace`` (which re-validates).
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import numbers
from dataclasses import dataclass, field

from hsv_casadi.errors import ParameterError
from hsv_casadi.names import VEHICLE_PARAMETERS

#: The plausible range of every dimensional parameter whose physical limit alone is open-ended
#: (positive, say): (low, high) in internal units, both included. A value outside describes no
#: vehicle this model is for, and in the graph it overflows or makes a matrix singular (a control
#: surface 1e300 ft away, a mass of 5e-324 slug/ft), so a case is refused with the key named
#: instead of giving numbers that mean nothing. Wide on purpose: the paper's vehicle sits well
#: inside each (docs/conventions.md, "Case files").
PLAUSIBLE: dict[str, tuple[float, float]] = {
    "geometry.length": (1.0, 2000.0),  # ft
    "geometry.S_cs": (0.0, 2000.0),  # ft (area per unit width)
    "geometry.z_cs": (-2000.0, 2000.0),  # ft
    "mass.mass": (1.0, 1.0e6),  # slug/ft
    "mass.Iyy": (1.0, 1.0e12),  # slug ft^2/ft
    "mass.g": (1.0, 100.0),  # ft/s^2
    "elastic.m_bar": (1.0e-3, 1.0e9),  # slug ft^2/ft
    "elastic.omega": (0.1, 1000.0),  # rad/s
    "elastic.zeta": (0.0, 1.0),
    "gas.R": (100.0, 1.0e5),  # ft^2/(s^2 R)
    "engine.A_N": (1.0, 100.0),
    "engine.A_e": (0.0, 2000.0),  # ft (area per unit width)
    "freestream.mach": (0.0, 50.0),
    "freestream.pressure": (0.0, 3.0e4),  # psf
    "freestream.temperature": (0.0, 6000.0),  # R
    "freestream.velocity": (0.0, 6.0e4),  # ft/s
    "T0": (0.0, 2.0e4),  # R
    "limits.T0_max": (0.0, 2.0e4),  # R
    "limits.eta_max": (0.0, 1000.0),
    "q": (-10.0, 10.0),  # rad/s
    "eta": (-1000.0, 1000.0),
    "eta_dot": (-1.0e4, 1.0e4),  # 1/s
    "altitude": (-2.0e4, 1.0e6),  # ft
}


def _check(name: str, value: float, *, low: float | None = None, high: float | None = None,
           low_open: bool = True, high_open: bool = True, unit: str = "") -> None:
    """``value`` is a finite number inside its physical range (``low``, ``high``, open or closed)
    and inside :data:`PLAUSIBLE`'s range for ``name`` where it has one."""
    try:
        finite = not isinstance(value, bool) and isinstance(value, numbers.Real) and math.isfinite(value)
    except OverflowError:  # an integer too large for a float
        finite = False
    if not finite:
        shown = repr(value) if len(repr(value)) <= 40 else f"{repr(value)[:20]}... ({len(repr(value))} digits)"
        reason = f"{shown}: must be a finite number"
        raise ParameterError(f"{name} = {reason}", argument=name, reason=reason)
    value = float(value)
    if name in PLAUSIBLE:  # the tighter of the physical and the plausible bounds
        p_lo, p_hi = PLAUSIBLE[name]
        if low is None or p_lo > low:
            low, low_open = p_lo, p_lo == 0.0 and low_open
        if high is None or p_hi < high:
            high, high_open = p_hi, False
    bad_low = low is not None and (value <= low if low_open else value < low)
    bad_high = high is not None and (value >= high if high_open else value > high)
    if bad_low or bad_high:
        lo = "(" if low_open else "["
        hi = ")" if high_open else "]"
        rng = f"{lo}{'-inf' if low is None else f'{low:g}'}, {'inf' if high is None else f'{high:g}'}{hi}"
        u = f" {unit}" if unit else ""
        reason = f"{value:g}{u} is outside the allowed range {rng}{u}"
        raise ParameterError(f"{name} = {reason}", argument=name, reason=reason,
                             value=value, low=low, high=high, unit=unit)


@dataclass(frozen=True)
class Geometry:
    """Two-dimensional vehicle section (paper Fig. 2); lengths in ft, angles in rad.

    Body axes: origin at the mass centre, x forward along the flat upper surface, z down.
    ``height``, ``L1``, ``L2`` are derived from ``length``, ``tau1``, ``tau2`` so that
    h = L1 tan(tau1) = L2 tan(tau2) and L = L1 + L2 hold exactly (docs/model/00-summary.md §6).
    """

    length: float  #: L, vehicle length [ft]
    tau1: float  #: fore-body (lower ramp) angle [rad]
    tau2: float  #: afterbody / external-nozzle angle [rad]
    x_cg: float  #: x-bar, mass centre aft of the nose [ft]
    z_cg: float  #: z-bar, mass centre below the upper surface [ft]
    x_cs: float  #: control-surface force point, body x from the mass centre [ft]
    z_cs: float  #: control-surface force point, body z from the mass centre [ft]
    S_cs: float  #: control-surface area per unit width S_cs/b [ft]

    def __post_init__(self) -> None:
        _check("geometry.length", self.length, low=0.0, unit="ft")
        _check("geometry.tau1", self.tau1, low=0.0, high=math.pi / 2, unit="rad")
        _check("geometry.tau2", self.tau2, low=0.0, high=math.pi / 2, unit="rad")
        _check("geometry.S_cs", self.S_cs, low=0.0, low_open=False, unit="ft")
        _check("geometry.x_cg", self.x_cg, low=0.0, high=self.length, unit="ft")
        depth = self.depth_at(self.x_cg)
        _check("geometry.z_cg", self.z_cg, low=0.0, high=depth, unit="ft")
        _check("geometry.x_cs", self.x_cs, low=self.x_cg - self.length, high=self.x_cg,
               low_open=False, high_open=False, unit="ft")
        _check("geometry.z_cs", self.z_cs, unit="ft")

    @property
    def height(self) -> float:
        """h = L / (cot tau1 + cot tau2), upper surface to lower apex [ft]."""
        return self.length / (1.0 / math.tan(self.tau1) + 1.0 / math.tan(self.tau2))

    @property
    def L1(self) -> float:
        """Nose-to-apex horizontal length h cot tau1 [ft]."""
        return self.height / math.tan(self.tau1)

    @property
    def L2(self) -> float:
        """Apex-to-tail horizontal length h cot tau2 [ft]."""
        return self.height / math.tan(self.tau2)

    @property
    def l1(self) -> float:
        """Fore-body surface length L1 / cos tau1 [ft]."""
        return self.L1 / math.cos(self.tau1)

    @property
    def l2(self) -> float:
        """Afterbody surface length L2 / cos tau2 [ft]."""
        return self.L2 / math.cos(self.tau2)

    def depth_at(self, x_from_nose: float) -> float:
        """Section depth below the upper surface at ``x_from_nose`` aft of the nose [ft]."""
        if x_from_nose <= self.L1:
            return x_from_nose * math.tan(self.tau1)
        return (self.length - x_from_nose) * math.tan(self.tau2)


@dataclass(frozen=True)
class MassProperties:
    """Rigid-body mass properties per unit width (Eqs. 63-66)."""

    mass: float  #: m [slug/ft]
    Iyy: float  #: pitch inertia [slug*ft^2/ft]
    g: float  #: gravitational acceleration [ft/s^2]

    def __post_init__(self) -> None:
        _check("mass.mass", self.mass, low=0.0, unit="slug/ft")
        _check("mass.Iyy", self.Iyy, low=0.0, unit="slug*ft^2/ft")
        _check("mass.g", self.g, low=0.0, unit="ft/s^2")


@dataclass(frozen=True)
class ElasticMode:
    """The single bending mode (Eq. 72, Fig. 3).

    eta is the generalized coordinate, handled like an angle in rad: it rotates the fore-body
    by dtau1*eta and the afterbody by dtau2*eta about the apex.
    """

    m_bar: float  #: generalized mass [slug*ft^2/ft]
    omega: float  #: in-vacuo natural frequency omega_1 [rad/s]
    zeta: float  #: structural damping ratio zeta_1 [-]
    dtau1: float  #: fore-body slope change per unit eta [rad]
    dtau2: float  #: afterbody slope change per unit eta [rad]

    def __post_init__(self) -> None:
        _check("elastic.m_bar", self.m_bar, low=0.0, unit="slug*ft^2/ft")
        _check("elastic.omega", self.omega, low=0.0, unit="rad/s")
        _check("elastic.zeta", self.zeta, low=0.0, low_open=False)
        _check("elastic.dtau1", self.dtau1, low=-math.pi / 2, high=math.pi / 2, unit="rad")
        _check("elastic.dtau2", self.dtau2, low=-math.pi / 2, high=math.pi / 2, unit="rad")


@dataclass(frozen=True)
class Gas:
    """Perfect-gas and Newtonian-flow constants (Eqs. 7-9, 17-25)."""

    gamma: float  #: ratio of specific heats of the vehicle's gas dynamics [-]
    C_pN: float  #: Newtonian stagnation pressure coefficient [-]
    R: float  #: gas constant used in the paper's altitude factor c1 (Eq. 78) [ft^2/(s^2*R)]

    def __post_init__(self) -> None:
        _check("gas.gamma", self.gamma, low=1.0, high=5.0 / 3.0, high_open=False)
        _check("gas.C_pN", self.C_pN, low=0.0, high=2.0, high_open=False)
        _check("gas.R", self.R, low=0.0, unit="ft^2/(s^2*R)")


@dataclass(frozen=True)
class Engine:
    """SCRAMjet geometry (Eqs. 17-25, 37)."""

    A_N: float  #: internal-nozzle area ratio A_e/A_3 [-], fixed
    A_e: float  #: engine exit area per unit width A_e/b [ft], fixed

    def __post_init__(self) -> None:
        _check("engine.A_N", self.A_N, low=1.0)
        _check("engine.A_e", self.A_e, low=0.0, unit="ft")


@dataclass(frozen=True)
class Freestream:
    """A freestream set directly, as the paper does (docs/model/00-summary.md §8).

    The speed of sound is a = V/M (977.556 ft/s for the paper's case), which is not
    sqrt(gamma R T); T enters only the static temperatures and c1.
    """

    mach: float  #: M_inf [-]
    pressure: float  #: P_inf [psf]
    temperature: float  #: T_inf [R]
    velocity: float  #: V_inf [ft/s]

    def __post_init__(self) -> None:
        _check("freestream.mach", self.mach, low=0.0)
        _check("freestream.pressure", self.pressure, low=0.0, unit="psf")
        _check("freestream.temperature", self.temperature, low=0.0, unit="R")
        _check("freestream.velocity", self.velocity, low=0.0, unit="ft/s")

    @property
    def speed_of_sound(self) -> float:
        """a_inf = V_inf / M_inf [ft/s]."""
        return self.velocity / self.mach

    def with_mach(self, mach: float) -> Freestream:
        """Same altitude (P, T, a fixed), another Mach: V = M a."""
        _check("mach", mach, low=0.0)
        return Freestream(mach, self.pressure, self.temperature, mach * self.speed_of_sound)


@dataclass(frozen=True)
class Controls:
    """Control vector u = [delta, A_D, T0] (paper order)."""

    delta: float  #: control-surface deflection [rad]
    A_D: float  #: diffuser area ratio A_2/A_1 [-]
    T0: float  #: combustor total-temperature rise [R]

    def __post_init__(self) -> None:
        _check("delta", self.delta, low=-math.pi / 2, high=math.pi / 2, unit="rad")
        _check("A_D", self.A_D, low=0.0, high=1.0)
        _check("T0", self.T0, low=0.0, low_open=False, unit="R")

    def as_list(self) -> list[float]:
        return [self.delta, self.A_D, self.T0]


@dataclass(frozen=True)
class EvaluationPoint:
    """Where the loads and their derivatives are evaluated: (M_inf, alpha, q, eta, eta_dot) and
    the controls at a freestream (Table 5's inputs). Not an equilibrium: the paper's point lifts
    2.4 times the weight (docs/model/00-summary.md §9); a trim is a :class:`~hsv_casadi.trim.TrimPoint`."""

    freestream: Freestream
    alpha: float  #: angle of attack [rad]
    controls: Controls
    q: float = 0.0  #: pitch rate [rad/s]
    eta: float = 0.0  #: elastic coordinate [rad-like]
    eta_dot: float = 0.0  #: elastic rate [1/s]

    def __post_init__(self) -> None:
        _check("alpha", self.alpha, low=-math.pi / 2, high=math.pi / 2, unit="rad")
        for name in ("q", "eta", "eta_dot"):
            _check(name, getattr(self, name))

    @property
    def z(self) -> list[float]:
        """The perturbation vector z = [M_inf, alpha, q, eta, eta_dot] of Eqs. (14)-(16)."""
        return [self.freestream.mach, self.alpha, self.q, self.eta, self.eta_dot]


@dataclass(frozen=True)
class Limits:
    """Actuator limits and constraint margins used by trim (its physical constraints)."""

    delta_min: float = math.radians(-30.0)  #: [rad]
    delta_max: float = math.radians(45.0)  #: [rad]
    A_D_min: float = 0.03  #: [-]
    A_D_max: float = 0.99  #: [-], < 1
    T0_max: float = 4000.0  #: [R]
    eta_max: float = 10.0  #: |eta| bound [rad-like]
    theta_L_min: float = math.radians(0.5)  #: fore-body flow deflection lower bound [rad]
    plate_deflection_min: float = math.radians(0.5)  #: control-surface flow deflection alpha + delta [rad]
    alpha_min: float = math.radians(-10.0)  #: [rad]
    alpha_max: float = math.radians(10.0)  #: [rad]
    diffuser_margin: float = 0.05  #: M2 >= 1 + margin
    choke_margin: float = 0.05  #: M3 >= 1 + margin
    plume_margin: float = 0.0  #: Pe/P_inf >= 1 + margin

    def __post_init__(self) -> None:
        for name in ("delta_min", "delta_max", "alpha_min", "alpha_max"):
            _check(f"limits.{name}", getattr(self, name), low=-math.pi / 2, high=math.pi / 2, unit="rad")
        _check("limits.A_D_min", self.A_D_min, low=0.0, high=1.0)
        _check("limits.A_D_max", self.A_D_max, low=0.0, high=1.0)
        for lower, upper in (("delta_min", "delta_max"), ("alpha_min", "alpha_max"), ("A_D_min", "A_D_max")):
            lo, hi = getattr(self, lower), getattr(self, upper)
            if not lo < hi:
                u = "" if lower == "A_D_min" else " rad"
                reason = f"{hi:g}{u} must be greater than limits.{lower} = {lo:g}{u}"
                raise ParameterError(f"limits.{upper} = {reason}", argument=f"limits.{upper}", reason=reason, value=hi)
        _check("limits.T0_max", self.T0_max, low=0.0, unit="R")
        _check("limits.eta_max", self.eta_max, low=0.0)
        _check("limits.theta_L_min", self.theta_L_min, low=0.0, low_open=False, high=math.pi / 2, unit="rad")
        _check("limits.plate_deflection_min", self.plate_deflection_min, low=0.0, low_open=False,
               high=math.pi / 2, unit="rad")
        _check("limits.diffuser_margin", self.diffuser_margin, low=0.0, low_open=False, high=1.0)
        _check("limits.choke_margin", self.choke_margin, low=0.0, low_open=False, high=1.0)
        _check("limits.plume_margin", self.plume_margin, low=0.0, low_open=False, high=10.0)


@dataclass(frozen=True)
class Vehicle:
    """Everything the model graph needs about one vehicle, plus its nominal evaluation point."""

    name: str
    geometry: Geometry
    mass: MassProperties
    elastic: ElasticMode
    gas: Gas
    engine: Engine
    nominal: EvaluationPoint  #: the case's nominal (linearization) point and freestream
    limits: Limits = field(default_factory=Limits)
    altitude: float | None = None  #: the case's stated altitude [ft], informational
    source: tuple[tuple[str, str], ...] = ()  #: [source] table of the case file

    def __post_init__(self) -> None:
        if self.altitude is not None:
            _check("altitude", self.altitude, unit="ft")


def case_hash(vehicle: Vehicle) -> str:
    """A short hash of every number and name of a case (its dataclasses), independent of the
    file's layout: the one provenance key of sweeps, exports and reports."""

    return hashlib.sha256(repr(dataclasses.asdict(vehicle)).encode()).hexdigest()[:16]


def vehicle_value(vehicle: Vehicle, name: str) -> float:
    """The vehicle's value of a vehicle parameter (:data:`~hsv_casadi.names.VEHICLE_PARAMETERS`)."""
    table, attr = VEHICLE_PARAMETERS[name][0].split(".")
    return float(getattr(getattr(vehicle, table), attr))


def vehicle_parameter_problem(vehicle: Vehicle, name: str, value: float) -> tuple[str | None, str] | None:
    """None where the vehicle with the vehicle parameter ``name`` = ``value`` is valid; else (the
    other field it puts out of its range, None for its own range; the reason)."""
    try:
        vehicle_with(vehicle, {name: value})
    except ParameterError as e:
        return (None if e.argument == VEHICLE_PARAMETERS[name][0] else e.argument), e.reason
    return None


def vehicle_with(vehicle: Vehicle, values: dict[str, float]) -> Vehicle:
    """The vehicle with the named vehicle parameters set (internal units), validated as any case
    (a ParameterError names the field and its range); other names (force scales) are ignored."""
    for name, value in values.items():
        if name in VEHICLE_PARAMETERS:
            table, attr = VEHICLE_PARAMETERS[name][0].split(".")
            vehicle = dataclasses.replace(vehicle, **{table: dataclasses.replace(getattr(vehicle, table),
                                                                                 **{attr: float(value)})})
    return vehicle
