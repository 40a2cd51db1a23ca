"""Algorithmic derivatives of the loads and of f agree with central finite differences."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from hsv_casadi.derivatives import stability_derivatives
from hsv_casadi.linearize import jacobian_model
from hsv_casadi.model import build_model
from hsv_casadi.model.vehicle import point_args
from hsv_casadi.parameters import Controls

DEG = math.pi / 180


def _points(nominal):
    """The nominal point and valid points away from it, including q, eta, eta_dot != 0."""
    yield nominal
    yield dataclasses.replace(nominal, q=0.02, eta=0.3, eta_dot=-0.5)
    yield dataclasses.replace(nominal, freestream=nominal.freestream.with_mach(10.0), alpha=1.0 * DEG,
                              controls=Controls(10 * DEG, 0.25, 1500.0))
    yield dataclasses.replace(nominal, q=-0.05, alpha=-4 * DEG, controls=Controls(20 * DEG, 0.12, 1800.0))


def _central(fun, x0, h):
    cols = []
    for i in range(len(x0)):
        e = np.zeros(len(x0))
        e[i] = h[i]
        cols.append((fun(x0 + e) - fun(x0 - e)) / (2 * h[i]))
    return np.column_stack(cols)


@pytest.mark.parametrize("index", range(4))
def test_load_jacobians_match_central_differences(paper_model, paper_vehicle, index):
    point = list(_points(paper_vehicle.nominal))[index]
    d = stability_derivatives(paper_model, point)
    z0, u0, fs = (np.array(a, dtype=float) for a in point_args(point))
    y0 = np.concatenate([z0, u0])
    steps = np.array([1e-4, 1e-6, 1e-6, 1e-6, 1e-5, 1e-6, 1e-7, 1e-3])

    for i, part in enumerate(("aero", "thrust", "exhaust")):
        def load(y, i=i):
            return np.asarray(paper_model.forces(y[:5], y[5:], fs, paper_model.vehicle.geometry.x_cg)[i],
                              dtype=float).ravel()

        fd = _central(load, y0, steps)
        ad = d.part(part)
        scale = np.abs(ad).max(axis=1, keepdims=True) + 1e-300
        np.testing.assert_allclose(ad / scale, fd / scale, atol=2e-7, err_msg=part)


@pytest.mark.parametrize("mode", ["fixed", "atmosphere"])
def test_state_jacobian_matches_central_differences(paper_vehicle, mode):
    model = build_model(paper_vehicle, freestream=mode)
    V = 7820.45
    x0 = np.array([85000.0, V * math.cos(-2 * DEG), -2 * DEG, -1 * DEG, 0.01, 0.2, -0.1])
    u0 = np.array(paper_vehicle.nominal.controls.as_list())
    p = model.default_p()
    lin = jacobian_model(model, x0, u0, p)

    def fx(x):
        return np.asarray(model.f(x, u0, p), dtype=float).ravel()

    def fu(u):
        return np.asarray(model.f(x0, u, p), dtype=float).ravel()

    fdA = _central(fx, x0, np.array([1.0, 1e-2, 1e-6, 1e-6, 1e-6, 1e-6, 1e-5]))
    fdB = _central(fu, u0, np.array([1e-6, 1e-7, 1e-3]))
    for ad, fd in ((lin.A, fdA), (lin.B, fdB)):
        scale = np.abs(ad).max(axis=1, keepdims=True) + 1e-300
        np.testing.assert_allclose(ad / scale, fd / scale, atol=3e-7)
    if mode == "fixed":
        assert np.all(lin.A[:, 0] == 0.0)  # altitude does not enter the fixed-freestream graph
    else:
        assert np.abs(lin.A[1:, 0]).max() > 0.0
