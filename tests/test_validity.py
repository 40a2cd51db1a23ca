"""Where the physics has no solution the model says which limit, never a silent NaN."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from hsv_casadi.derivatives import stability_derivatives
from hsv_casadi.errors import PhysicsError
from hsv_casadi.parameters import Controls

DEG = math.pi / 180


def _at(nominal, *, mach=None, alpha=None, A_D=None, T0=None):
    c = nominal.controls
    fs = nominal.freestream if mach is None else nominal.freestream.with_mach(mach)
    return dataclasses.replace(
        nominal, freestream=fs, alpha=nominal.alpha if alpha is None else alpha,
        controls=Controls(c.delta, c.A_D if A_D is None else A_D, c.T0 if T0 is None else T0))


@pytest.mark.parametrize(
    ("kwargs", "limit", "words"),
    [
        ({"mach": 6.0}, "combustor thermal choking", "T0* = "),
        ({"T0": 4000.0}, "combustor thermal choking", "choked"),
        ({"A_D": 0.015}, "diffuser unstart", "needs A_D > 0.0200"),
        ({"alpha": -15 * DEG}, "newtonian fore-body", "theta_L = -1.000 deg"),
    ],
)
def test_invalid_points_raise_physics_error(paper_model, paper_vehicle, kwargs, limit, words):
    point = _at(paper_vehicle.nominal, **kwargs)
    with pytest.raises(PhysicsError) as info:
        stability_derivatives(paper_model, point)
    assert info.value.limit == limit
    assert words in str(info.value)


def test_over_expanded_exhaust_is_reported(paper_model, paper_vehicle):
    # a large diffuser area ratio and little heat leave Pe below P_inf
    point = _at(paper_vehicle.nominal, A_D=0.9, T0=0.0)
    checks = dict(zip(
        ("theta_L", "start", "A_D_unstart", "choke", "T0_choke", "ratio"),
        np.asarray(paper_model.forces(point.z, point.controls.as_list(),
                                      [44.95, 396.36, 977.556])[6]).ravel()))
    assert checks["ratio"] < 1.0
    with pytest.raises(PhysicsError, match="over-expanded exhaust"):
        paper_model.evaluate(point)


def test_graph_stays_finite_past_every_limit(paper_model, paper_vehicle):
    """The unselected / clamped branches keep values and Jacobians finite (no NaN for IPOPT)."""
    fs = [44.95, 396.36, 977.556]
    for z, u in [([6.0, -2 * DEG, 0, 0, 0], [0.5, 0.1482, 2000.0]),
                 ([8.0, -2 * DEG, 0, 0, 0], [0.5, 0.01, 2000.0]),
                 ([8.0, -2 * DEG, 0, 0, 0], [0.5, 0.1482, 6000.0]),
                 ([8.0, -2 * DEG, 0, 0, 0], [0.5, 0.9, 0.0])]:
        values = [np.asarray(v) for v in paper_model.forces(z, u, fs)]
        jac = [np.asarray(v) for v in paper_model.forces_jacobian(z, u, fs)]
        assert all(np.isfinite(v).all() for v in values + jac)
