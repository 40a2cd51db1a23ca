"""CasADi's algorithmic Jacobian of the nonlinear loads equals the paper's closed forms.

Closed forms: hsv_casadi.analytic (Tables 1-4 with Eqs. 26-62), implemented without CasADi.
Agreement: <= 1e-9 relative per entry, 1e-12 absolute where the closed form is zero, at the
nominal point and at valid points away from it (q = eta = eta_dot = 0, where the printed
closed forms hold).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from hsv_casadi.analytic import closed_form_derivatives
from hsv_casadi.derivatives import stability_derivatives
from hsv_casadi.parameters import Controls, Freestream

DEG = math.pi / 180

POINTS = {
    "nominal": {},
    "mach 10, alpha 1 deg": {"mach": 10.0, "alpha": 1.0 * DEG, "controls": (15 * DEG, 0.2, 1500.0)},
    "mach 7, other altitude": {"mach": 7.0, "alpha": -1.0 * DEG, "controls": (25 * DEG, 0.16, 1200.0),
                               "fs": (30.0, 410.0, 990.0)},
    "no heat": {"controls": (30.02 * DEG, 0.1482, 0.0)},
}


def _point(nominal, mach=None, alpha=None, controls=None, fs=None):
    freestream = nominal.freestream
    if fs is not None:
        P, T, a = fs
        m = mach or freestream.mach
        freestream = Freestream(m, P, T, m * a)
    elif mach is not None:
        freestream = freestream.with_mach(mach)
    return dataclasses.replace(
        nominal, freestream=freestream, alpha=nominal.alpha if alpha is None else alpha,
        controls=nominal.controls if controls is None else Controls(*controls))


@pytest.mark.parametrize("name", list(POINTS))
@pytest.mark.parametrize("part", ["aero", "thrust", "exhaust"])
def test_ad_equals_closed_form(paper_model, paper_vehicle, name, part):
    point = _point(paper_vehicle.nominal, **POINTS[name])
    ad = stability_derivatives(paper_model, point).part(part)
    cf = closed_form_derivatives(paper_vehicle, point)[part]
    zero = cf == 0.0
    assert np.all(np.abs(ad[zero]) <= 1e-12), (name, part, ad[zero])
    np.testing.assert_allclose(ad[~zero], cf[~zero], rtol=1e-9, atol=0)
