"""U.S. Standard Atmosphere, 1976, from 0 to 86 km geometric altitude, written once in CasADi-safe operations.

Source: *U.S. Standard Atmosphere, 1976* (NOAA-S/T 76-1562), Section 1.2.  Below 86 km the
standard is seven layers in geopotential altitude H (Table 4), each with a constant gradient
L_b of the molecular-scale temperature T_M:

* geopotential altitude        H = r0 Z / (r0 + Z)                                  (Eq. 18)
* temperature                  T_M = T_b + L_b (H - H_b)                            (Eq. 23)
* pressure, L_b != 0           P = P_b [T_b / (T_b + L_b (H - H_b))]^(g0 / (R L_b))  (Eq. 33a)
* pressure, L_b == 0           P = P_b exp[-g0 (H - H_b) / (R T_b)]                  (Eq. 33b)
* density                      rho = P / (R T_M)                                     (Eq. 42)
* speed of sound               a = sqrt(gamma R T_M)                                 (Eq. 50)
* gravity (for reference)      g = g0 [r0 / (r0 + Z)]^2                              (Eq. 17)

Symbols and internal units: Z geometric altitude [ft]; H geopotential altitude [ft', i.e.
geopotential ft]; r0 = 6 356 766 m, the effective Earth radius of Eq. 18 [ft]; g0 = 9.80665
m/s^2 [ft/s^2]; R = 287.05287 J/(kg K) [ft^2/(s^2 R)]; gamma = 1.4 [-]; T [degree Rankine];
P [psf]; rho [slug/ft^3]; a [ft/s].  The standard's SI constants are
converted once, below, with the factors of :mod:`hsv_casadi.units`; the kernel then works in
internal units only.  The base pressures P_b are computed from Eqs. 33a/33b layer by layer
(not copied from the rounded Table 4), so P is continuous across every layer boundary.

Gas constant: R = 287.05287 J/(kg K) is the value docs/conventions.md mandates, ICAO 1993's
R*/M0 with M0 = 28.964420 kg/kmol.  The 1976 standard's own R*/M0 = 8314.32/28.9644 is
287.05307, 7e-7 larger; its printed base pressures (Table 4: 22632.06, 5474.889, 868.0187,
110.9063, 66.93887, 3.956420 Pa) therefore lie above the ones computed here by up to 7e-6
relative (at 71 km'); ICAO 1993, whose tables use 287.05287, agrees with this module.

Temperature: this module returns the molecular-scale temperature T_M.  It equals the
kinetic temperature T up to 80 km geometric; between 80 and 86 km the standard's kinetic
temperature is T = T_M M/M0 with M/M0 falling from 1 to 0.999579 (tabulated in the standard), a difference of
at most 0.042 %.  T_M is what the standard itself uses in Eqs. 42 and 50, so returning it keeps
P = rho R T and a = sqrt(gamma R T) exact.

Every operation is one that Python floats, numpy arrays and casadi SX/MX accept, so
:func:`us1976` serves numbers and symbols, and the altitude derivatives of T, P, rho and a
flow through a CasADi graph by algorithmic differentiation (STYLE habit 1).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from hsv_casadi.errors import AtmosphereError
from hsv_casadi.units import FT_PER_M, PSF_PER_PA, RANKINE_PER_KELVIN

# --- constants of the standard, in internal units -----------------------------------------------

#: gamma, ratio of specific heats of air [-] (US 1976, the speed of sound of Eq. 50).
GAMMA_AIR = 1.4
#: R, gas constant of air: 287.05287 J/(kg K) = 1716.56 ft^2/(s^2 R) (docs/conventions.md; ICAO 1993).
R_AIR = 287.05287 * FT_PER_M**2 / RANKINE_PER_KELVIN
#: g0, sea-level gravitational acceleration: 9.80665 m/s^2 [ft/s^2].
G0 = 9.80665 * FT_PER_M
#: r0, the effective Earth radius of the geopotential altitude (Eq. 18): 6 356 766 m [ft].
R0_FT = 6356766.0 * FT_PER_M
#: T0, sea-level temperature: 288.15 K [R].
T0_R = 288.15 * RANKINE_PER_KELVIN
#: P0, sea-level pressure: 101325 Pa [psf].
P0_PSF = 101325.0 * PSF_PER_PA

#: Lowest geometric altitude [ft] at which the float path evaluates.
H_MIN_FT = 0.0
#: Highest geometric altitude [ft]: 86 km, the top of the standard's seven lower layers.
H_MAX_FT = 86000.0 * FT_PER_M

#: The standard's layers below 86 km (Table 4): (base geopotential altitude [km'],
#: molecular-scale temperature gradient [K/km']).  The last top is 84.852 km' (= 86 km).
_LAYER_TABLE_SI: tuple[tuple[float, float], ...] = (
    (0.0, -6.5),
    (11.0, 0.0),
    (20.0, 1.0),
    (32.0, 2.8),
    (47.0, 0.0),
    (51.0, -2.8),
    (71.0, -2.0),
)
_FT_PER_KM = 1000.0 * FT_PER_M

#: Numerical continuation outside [0, 86 km]: the lowest layer's law is continued down to
#: -5 km' (as ICAO 1993 does below sea level) and the highest layer's law up to 100 km'
#: (not physics: it keeps a trim iterate that strays above 86 km on a smooth, monotone
#: atmosphere); beyond these the values are held.  Geopotential ft.
_H_CONTINUE_LOW_FT = -5.0 * _FT_PER_KM
_H_CONTINUE_HIGH_FT = 100.0 * _FT_PER_KM


@dataclass(frozen=True)
class Layer:
    """One layer of Table 4 in internal units.

    The layer holds for ``H_base <= H < H_top``; its formulas are evaluated with H clamped to
    ``[clamp_low, clamp_high]`` (the layer itself, or the continuation band for the outermost
    layers) so that no layer produces a non-finite value or derivative at any altitude.
    """

    H_base: float  #: H_b, base geopotential altitude [ft']
    H_top: float  #: top geopotential altitude [ft'] (the next layer's base)
    T_base: float  #: T_b, molecular-scale temperature at the base [R]
    lapse: float  #: L_b, temperature gradient dT_M/dH [R/ft']
    P_base: float  #: P_b, pressure at the base [psf], from Eqs. 33a/33b of the layers below
    clamp_low: float  #: lower end of the H used in this layer's formulas [ft']
    clamp_high: float  #: upper end of the H used in this layer's formulas [ft']


def _layer_temperature_pressure(layer: Layer, H: Any) -> tuple[Any, Any]:
    """T_M [R] and P [psf] of one layer at geopotential altitude ``H`` [ft'] (Eqs. 23, 33a, 33b).

    H is clamped to the layer's own range first, so the power base T_b / T_M stays positive
    and the exponential's argument bounded for every input: the unselected layers that
    :func:`_select_layer` evaluates stay finite, and so do their derivatives.
    """
    dH = ca.fmin(ca.fmax(H, layer.clamp_low), layer.clamp_high) - layer.H_base
    T = layer.T_base + layer.lapse * dH  # Eq. 23
    if layer.lapse == 0.0:
        P = layer.P_base * ca.exp(-G0 / (R_AIR * layer.T_base) * dH)  # Eq. 33b
    else:
        P = layer.P_base * (layer.T_base / T) ** (G0 / (R_AIR * layer.lapse))  # Eq. 33a
    return T, P


def _build_layers() -> tuple[Layer, ...]:
    """Table 4 in internal units, with T_b (Eq. 23) and P_b (Eqs. 33a/33b) carried upwards.

    Each base value is the layer below evaluated at its top by the same kernel the model uses,
    so T and P are continuous across the boundaries to rounding.
    """
    bases = [H_km * _FT_PER_KM for H_km, _ in _LAYER_TABLE_SI]
    tops = [*bases[1:], geopotential_altitude(H_MAX_FT)]
    layers: list[Layer] = []
    T_b, P_b = T0_R, P0_PSF
    for i, ((_, lapse_K_per_km), H_b, H_t) in enumerate(zip(_LAYER_TABLE_SI, bases, tops, strict=True)):
        layer = Layer(
            H_base=H_b,
            H_top=H_t,
            T_base=T_b,
            lapse=lapse_K_per_km * RANKINE_PER_KELVIN / _FT_PER_KM,
            P_base=P_b,
            clamp_low=_H_CONTINUE_LOW_FT if i == 0 else H_b,
            clamp_high=_H_CONTINUE_HIGH_FT if i == len(_LAYER_TABLE_SI) - 1 else H_t,
        )
        layers.append(layer)
        T_b, P_b = (float(v) for v in _layer_temperature_pressure(layer, H_t))
    return tuple(layers)


def geopotential_altitude(h_ft: Any) -> Any:
    """H = r0 Z / (r0 + Z) (US 1976, Eq. 18): geometric Z [ft] -> geopotential H [ft'].

    CasADi-safe (float, numpy, SX, MX).
    """
    return R0_FT * h_ft / (R0_FT + h_ft)


def gravity(h_ft: Any) -> Any:
    """g = g0 [r0 / (r0 + Z)]^2 (US 1976, Eq. 17) [ft/s^2] at geometric altitude Z [ft].

    CasADi-safe.  The atmosphere's hydrostatic balance dP/dZ = -rho g holds with this g.
    """
    return G0 * (R0_FT / (R0_FT + h_ft)) ** 2


#: The seven layers, 0 to 84.852 km' geopotential (0 to 86 km geometric), internal units.
LAYERS: tuple[Layer, ...] = _build_layers()


def _select_layer(H_ft: Any, values: list[Any]) -> Any:
    """``values[i]`` where layer i holds at geopotential altitude ``H_ft`` [ft'], CasADi-safe.

    Why a helper: the layer choice is a branch on a symbolic altitude, which a Python ``if``
    cannot make, so it is a chain of ``casadi.if_else`` (valid for SX, MX and numbers; below
    the first base the first layer applies, above the last base the last).  With the default
    ``short_circuit=False`` every layer is evaluated at every H.  casadi 3.8 happens to mask
    an unselected NaN, in the value and in its AD derivative (``if_else_zero`` is a ternary in
    the virtual machine and in generated C), but nothing else would: any selection by
    arithmetic (c a + (1 - c) b, a smooth blend, a backend or version that multiplies the
    derivative by the selector) turns it into 0 * NaN = NaN, and the lowest layer's power law
    is NaN from 44 km' up (T_M < 0).  So every entry of ``values`` must be finite, with finite
    derivatives, at every H; the layer kernel guarantees that by clamping H to its own layer's
    range (:func:`_layer_temperature_pressure`), which also keeps the highest layer finite
    above 178 km', where its T_M would reach zero.
    """
    out = values[-1]
    for layer_above, value in zip(reversed(LAYERS[1:]), reversed(values[:-1]), strict=True):
        out = ca.if_else(H_ft < layer_above.H_base, value, out)
    return out


def _us1976_kernel(h_ft: Any) -> tuple[Any, Any, Any, Any]:
    """The one physics kernel: T_M [R], P [psf], rho [slug/ft^3], a [ft/s] at geometric ``h_ft`` [ft].

    Eqs. 18, 23, 33a, 33b, 42, 50 of the U.S. Standard Atmosphere, 1976.  No range check.
    """
    H = geopotential_altitude(h_ft)
    per_layer = [_layer_temperature_pressure(layer, H) for layer in LAYERS]
    T = _select_layer(H, [t for t, _ in per_layer])
    P = _select_layer(H, [p for _, p in per_layer])
    rho = P / (R_AIR * T)  # Eq. 42
    a = ca.sqrt(GAMMA_AIR * R_AIR * T)  # Eq. 50
    return T, P, rho, a


@functools.cache
def atmosphere_function() -> ca.Function:
    """The named SX Function ``us1976: h_ft -> (T_R, P_psf, rho_slug_ft3, a_ft_s)``, built once.

    Input h_ft: geometric altitude [ft].  Outputs: molecular-scale temperature T_M [R],
    pressure [psf], density [slug/ft^3], speed of sound [ft/s] (U.S. Standard Atmosphere,
    1976, Eqs. 18, 23, 33a, 33b, 42, 50).  It does not check the altitude: outside
    [H_MIN_FT, H_MAX_FT] it continues the lowest layer's law down to -5 km' and the highest
    layer's up to 100 km' (smooth, finite derivatives), and holds the values beyond.
    Numeric calls with a 1 x n row evaluate n altitudes at once.
    """
    h = ca.SX.sym("h_ft")
    T, P, rho, a = _us1976_kernel(h)
    return ca.Function("us1976", [h], [T, P, rho, a], ["h_ft"], ["T_R", "P_psf", "rho_slug_ft3", "a_ft_s"])


@functools.cache
def _scalar_call() -> Any:
    """:func:`atmosphere_function` through a FunctionBuffer (:class:`hsv_casadi.codegen.BufferedCall`):
    one altitude in a few microseconds, where a call with DM conversions takes about 25 (a
    controller asks for the speed of sound at every sample)."""
    from hsv_casadi.codegen import BufferedCall

    return BufferedCall(atmosphere_function())


def _range_text() -> str:
    return (f"[{H_MIN_FT:g}, {H_MAX_FT:.1f}] ft ([{H_MIN_FT / _FT_PER_KM:g}, "
            f"{H_MAX_FT / _FT_PER_KM:g}] km)")


def check_altitude(h_ft: float) -> None:
    """Raise :class:`AtmosphereError` unless ``h_ft`` is a finite geometric altitude in [0, 86 km] [ft].

    The message names the altitude in ft and km and the valid range.
    """
    h = float(h_ft)
    km = h / _FT_PER_KM
    if not math.isfinite(h):
        raise AtmosphereError(
            f"altitude h = {h!r} ft ({km:.9g} km) is not a finite number; the U.S. Standard "
            f"Atmosphere 1976 is evaluated for {_range_text()}", argument="altitude"
        )
    if h < H_MIN_FT or h > H_MAX_FT:
        raise AtmosphereError(
            f"altitude h = {h!r} ft ({km:.9g} km) is outside the valid range {_range_text()} "
            "of the U.S. Standard Atmosphere 1976", argument="altitude"
        )


def us1976(h_ft: Any) -> tuple[Any, Any, Any, Any]:
    """U.S. Standard Atmosphere, 1976 (NOAA-S/T 76-1562), Eqs. 18, 23, 33a, 33b, 42, 50.

    ``h_ft`` is the geometric altitude Z [ft].  Returns ``(T_R, P_psf, rho_slug_ft3, a_ft_s)``:
    molecular-scale temperature T_M [R] (see the module docstring for 80-86 km), pressure P
    [psf], density rho = P / (R T) [slug/ft^3] and speed of sound a = sqrt(gamma R T) [ft/s].

    * Python float or numpy scalar: the altitude is checked (:func:`check_altitude`) and the
      four values are Python floats.
    * numpy array: every element is checked; four arrays of the input's shape.
    * casadi DM: every element is checked; four DMs of the input's shape.
    * casadi SX or MX (any shape, element-wise): symbolic expressions.  A symbol cannot be
      checked, so the caller keeps h within [H_MIN_FT, H_MAX_FT] (a bound or a post-solve
      :func:`check_altitude`); outside it the result is the continuation of
      :func:`atmosphere_function`.

    The numeric paths evaluate :func:`atmosphere_function` and the symbolic ones build the
    same kernel's expressions, so numbers and symbols give bit-identical values.
    """
    if isinstance(h_ft, (ca.SX, ca.MX)):
        return _us1976_kernel(h_ft)
    if isinstance(h_ft, ca.DM):
        for value in h_ft.full().ravel():
            check_altitude(value)
        return _evaluate(np.asarray(h_ft.full(), dtype=float), as_dm=True)
    values = np.asarray(h_ft, dtype=float)
    if values.ndim == 0:
        check_altitude(float(values))
        T, P, rho, a = _scalar_call()(float(values))
        return float(T[0]), float(P[0]), float(rho[0]), float(a[0])
    for value in values.ravel():
        check_altitude(value)
    return _evaluate(values, as_dm=False)


def _evaluate(values: np.ndarray, *, as_dm: bool) -> tuple[Any, Any, Any, Any]:
    """Evaluate the cached Function at every element of ``values``, keeping its shape."""
    if values.size == 0:
        empty = np.zeros(values.shape)
        outputs: list[Any] = [empty.copy() for _ in range(4)]
    else:
        row = ca.DM(values.reshape(1, -1))
        outputs = [np.asarray(out.full()).reshape(values.shape) for out in atmosphere_function()(row)]
    if as_dm:
        outputs = [ca.DM(out) for out in outputs]
    T, P, rho, a = outputs
    return T, P, rho, a
