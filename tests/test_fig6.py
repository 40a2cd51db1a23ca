"""Fig. 6 open-loop eigenvalues from the model's own derivatives via Eqs. (73)-(81)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from reference import FIG6

from hsv_casadi.analysis import DISPLAY_UNITS, modal_analysis
from hsv_casadi.statespace import altitude_factor, paper_state_space


@pytest.fixture(scope="module")
def paper_ss(paper_vehicle, paper_derivatives):
    return paper_state_space(paper_vehicle, paper_derivatives)


def _match(eigs, re, im):
    return min(eigs, key=lambda s: abs(s - complex(re, im)))


@pytest.mark.parametrize("mode", list(FIG6))
def test_fig6_eigenvalue_to_printed_digits(paper_ss, mode):
    re, im, decimals = FIG6[mode]
    s = _match(np.linalg.eigvals(paper_ss.A), re, im)
    assert round(s.real, decimals) == pytest.approx(re, abs=1e-12)
    assert round(abs(s.imag), decimals) == pytest.approx(im, abs=1e-12)


def test_mode3_is_a_structural_zero(paper_ss):
    eigs = np.linalg.eigvals(paper_ss.A)
    assert np.min(np.abs(eigs)) <= 1e-6
    # h and u columns are proportional: column_h = c1 a_inf column_u (docs/model/04-dynamics.md §5)
    assert np.linalg.matrix_rank(paper_ss.A[:, :2], tol=1e-12 * np.abs(paper_ss.A[:, 1]).max()) == 1


def test_h_column_is_c1_a_times_u_column(paper_ss, paper_vehicle):
    c1 = altitude_factor(paper_vehicle, paper_vehicle.nominal)
    a = paper_vehicle.nominal.freestream.speed_of_sound
    np.testing.assert_allclose(paper_ss.A[:, 0], c1 * a * paper_ss.A[:, 1], rtol=1e-12, atol=0)


def test_modal_characteristics(paper_ss):
    modes = modal_analysis(paper_ss)
    assert len(modes) == 5  # 7 eigenvalues, two complex pairs
    # Fig. 6 prints the bending pair as -0.55 +- j16.46 and the unstable root as 2.31 (rad/s); the
    # frequency, damping and time to double they imply, within half a unit of the last printed digit
    bending = max(modes, key=lambda m: m.natural_frequency)
    re, im, dec = FIG6["mode2"]
    half = 0.5 * 10.0**-dec
    corners = [(abs(re) + sr * half, im + si * half) for sr in (-1, 1) for si in (-1, 1)]
    wn = [math.hypot(a, b) for a, b in corners]
    zeta = [a / math.hypot(a, b) for a, b in corners]
    assert min(wn) <= bending.natural_frequency <= max(wn), (bending.natural_frequency, wn)
    assert min(zeta) <= bending.damping_ratio <= max(zeta), (bending.damping_ratio, zeta)
    unstable = [m for m in modes if m.stability == "unstable"]
    assert len(unstable) == 1
    s5, _, dec5 = FIG6["mode5"]
    half5 = 0.5 * 10.0**-dec5
    assert math.log(2) / (s5 + half5) <= unstable[0].time_to_double <= math.log(2) / (s5 - half5)
    for m in modes:
        assert np.max(np.abs(m.eigenvector)) == pytest.approx(1.0)
        assert m.display_units[0] == "1000 ft" and m.display_units[2] == "deg"


def test_eigenvectors_satisfy_the_eigenproblem_in_display_units(paper_ss):
    scale = np.array([DISPLAY_UNITS[n][1] for n in paper_ss.state_names])
    A_display = scale[:, None] * paper_ss.A / scale[None, :]
    for m in modal_analysis(paper_ss):
        v = m.eigenvector
        np.testing.assert_allclose(A_display @ v, m.eigenvalue * v, atol=1e-9 * np.abs(A_display).max())
