"""Classified modes, transmission zeros and force-uncertainty sensitivities (docs/analysis.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from reference import FIG6, TABLE5

import hsv_casadi as hsv
from hsv_casadi.analysis import classify_modes, paper, paper_coordinates, participation_factors
from hsv_casadi.analysis.sensitivity import (
    eigenvalue_derivatives,
    family_at_trim,
    force_sensitivity,
    match,
    paper_point_family,
    scale_jacobian_function,
    scale_vector,
)
from hsv_casadi.analysis.zeros import (
    STANDARD_CHANNELS,
    output_matrices,
    pencil_zeros,
    system_pencil,
    transmission_zeros,
)
from hsv_casadi.errors import InputError
from hsv_casadi.linearize import LinearModel


@pytest.fixture(scope="module")
def paper_lin(paper_vehicle, paper_derivatives):
    return hsv.paper_state_space(paper_vehicle, paper_derivatives)


@pytest.fixture(scope="module")
def atm(paper_atm_model):
    return paper_atm_model  # the session's model (conftest.py)


@pytest.fixture(scope="module")
def level(atm):
    return hsv.require_converged(hsv.trim(atm, hsv.FlightCondition.from_mach_altitude(8.0, 85_000.0)))


@pytest.fixture(scope="module")
def trim_lin(atm, level, paper_vehicle):
    return paper_coordinates(hsv.linearize(atm, level), paper_vehicle.elastic.dtau1)


# --- modes ------------------------------------------------------------------------------------

def test_paper_point_classification(paper_lin):
    cls = classify_modes(paper_lin)
    assert [m.kind for m in cls.modes] == ["pitch", "zero", "height", "elastic"]
    pitch = cls.mode("pitch")
    assert pitch.is_real_pair
    s1, s2 = sorted((s.real for s in pitch.eigenvalues), reverse=True)
    assert round(s1, 2) == FIG6["mode5"][0] and round(s2, 1) == FIG6["mode4"][0]
    assert pitch.frequency == pytest.approx(math.sqrt(abs(s1 * s2)), rel=1e-12)
    assert "sqrt(|s1 s2|)" in pitch.frequency_definition
    assert pitch.damping_ratio is None  # a saddle: s1 s2 < 0
    phugoid, elastic = cls.mode("height"), cls.mode("elastic")
    assert phugoid.is_complex_pair and round(phugoid.eigenvalues[0].imag, 3) == FIG6["mode1"][1]
    assert elastic.frequency == pytest.approx(abs(elastic.eigenvalues[0]), rel=1e-12)
    assert elastic.damping_ratio == pytest.approx(-elastic.eigenvalues[0].real / abs(elastic.eigenvalues[0]))
    assert elastic.participation["elastic"] > 0.9 and pitch.participation["pitch"] > 0.9
    assert phugoid.participation["height"] > 0.9
    assert abs(cls.mode("zero").eigenvalues[0]) < 1e-9


def test_trim_classification(trim_lin):
    cls = classify_modes(trim_lin)
    kinds = [m.kind for m in cls.modes]
    assert sorted(kinds) == ["elastic", "height", "height", "pitch"]  # no structural zero: h is exact
    pitch = cls.mode("pitch")
    assert pitch.is_real_pair and min(s.real for s in pitch.eigenvalues) < 0 < max(s.real for s in pitch.eigenvalues)
    assert cls.mode("elastic").frequency == pytest.approx(16.9, abs=0.1)
    assert any(m.is_complex_pair for m in cls.modes if m.kind == "height")


def test_participation_columns_sum_to_one(paper_lin):
    _, P = participation_factors(paper_lin.A)
    np.testing.assert_allclose(P.sum(axis=0), 1.0, rtol=1e-12)


@settings(max_examples=15, deadline=None)
@given(st.lists(st.floats(-6, 6), min_size=7, max_size=7))
def test_classification_does_not_depend_on_state_units(paper_lin, logs):
    """Participation factors are invariant under a change of state units (diagonal scaling)."""
    s = 10.0 ** np.array(logs)
    A = (s[:, None] * paper_lin.A) / s[None, :]
    scaled = LinearModel(A, s[:, None] * paper_lin.B, state_names=paper_lin.state_names,
                         state_units=paper_lin.state_units)
    assert classify_modes(scaled).kinds == classify_modes(paper_lin).kinds


def test_classification_of_a_nonlinear_point(paper_model, paper_vehicle):
    lin = hsv.nonlinear_state_space(paper_model, paper_vehicle.nominal)
    assert [m.kind for m in classify_modes(lin).modes] == ["pitch", "zero", "height", "elastic"]


# --- zeros ------------------------------------------------------------------------------------

def test_known_siso_zero():
    """G(s) = (s - 1) / ((s + 1)(s + 2)) in controllable form: one zero at +1 (non-minimum phase)."""
    A = [[0.0, 1.0], [-2.0, -3.0]]
    B = [[0.0], [1.0]]
    # output y = x1 - x0 (numerator s - 1), made a state by z = T x so that C selects it
    T = np.array([[1.0, 0.0], [-1.0, 1.0]])  # z = T x: z1 = x1 - x0 is the output
    A2 = T @ np.array(A) @ np.linalg.inv(T)
    lin = LinearModel(A2, T @ np.array(B), state_names=("z0", "y"), state_units=("-", "-"), input_names=("u",),
                      input_units=("-",))
    z = transmission_zeros(lin, ["u"], ["y"])
    assert len(z.zeros) == 1 and z.zeros[0].value == pytest.approx(1.0, abs=1e-12)
    assert z.zeros[0].right_half_plane and z.non_minimum_phase and not z.zeros[0].cancels_pole


def test_known_mimo_zero():
    """G(s) = [[s - 1, 4], [4.5, 2(s - 1)]] / (s + 2) (Skogestad & Postlethwaite): one zero at s = 4."""
    A = np.array([[-2.0]])
    B = np.array([[1.0, -4.0 / 3.0]])
    C = np.array([[-3.0], [4.5]])
    D = np.diag([1.0, 2.0])
    z, _, _ = pencil_zeros(*system_pencil(A, B, C, D))
    np.testing.assert_allclose(z, [4.0], rtol=1e-12)


@pytest.mark.parametrize("channel", STANDARD_CHANNELS)
def test_zeros_agree_with_python_control(paper_lin, paper_vehicle, channel):
    control = pytest.importorskip("control")
    i, o = channel
    z = transmission_zeros(paper_lin, [i], [o], x_cg_ft=paper_vehicle.geometry.x_cg, g=paper_vehicle.mass.g)
    sys = control.ss(paper_lin.A, paper_lin.B[:, [paper_lin.input_index(i)]], z.C, z.D)
    theirs = np.asarray(control.zeros(sys), dtype=complex)
    ours = z.values
    assert len(ours) == len(theirs)
    for s in ours:
        assert np.min(np.abs(theirs - s)) <= 1e-6 * max(1.0, abs(s)), (s, theirs)


def test_delta_to_h_is_non_minimum_phase_and_delta_to_theta_is_not(paper_lin):
    assert transmission_zeros(paper_lin, ["delta"], ["h"]).non_minimum_phase
    theta = transmission_zeros(paper_lin, ["delta"], ["theta"])
    assert not theta.non_minimum_phase
    origin = [x for x in theta.zeros if x.at_origin]
    assert len(origin) == 1 and origin[0].cancels_pole  # the structural zero is unobservable in theta


def test_mimo_zeros_of_the_vehicle_agree_with_a_determinant(paper_lin):
    """delta, T0 -> theta, u: det G(z) = 0 at each finite zero that is not a pole."""
    z = transmission_zeros(paper_lin, ["delta", "T0"], ["theta", "u"])
    B = paper_lin.B[:, [paper_lin.input_index("delta"), paper_lin.input_index("T0")]]
    poles = paper_lin.eigenvalues()
    checked = 0
    for x in z.zeros:
        s = x.value
        if np.min(np.abs(poles - s)) < 1e-3 * max(1.0, abs(s)):
            continue
        G = z.C @ np.linalg.solve(s * np.eye(7) - paper_lin.A, B) + z.D
        sv = np.linalg.svd(G, compute_uv=False)
        assert sv[-1] <= 1e-7 * sv[0]
        checked += 1
    assert checked >= 2


def test_load_factor_rows(paper_lin, paper_vehicle, paper_derivatives):
    """At the mass centre, D_nz for delta is -Z_delta/(m g) (Eq. 69); ahead of it the q_dot row adds."""
    g, m = paper_vehicle.mass.g, paper_vehicle.mass.mass
    C, D = output_matrices(paper_lin, ["nz"], g=g)
    z_delta = paper_derivatives.total[1, 5]
    assert D[0, 0] == pytest.approx(-z_delta / (m * g), rel=1e-12)
    C2, D2 = output_matrices(paper_lin, ["nz"], g=g, lever_ft=30.0)
    np.testing.assert_allclose(C2 - C, 30.0 / g * paper_lin.A[[paper_lin.state_index("q")]], rtol=1e-12)
    np.testing.assert_allclose(D2 - D, 30.0 / g * paper_lin.B[[paper_lin.state_index("q")]], rtol=1e-12)


@pytest.mark.parametrize("inputs,outputs", [(["delta"], ["theta", "h"]), (["delta"], ["wind"]),
                                            (["rudder"], ["theta"]), (["delta", "delta"], ["h", "q"])])
def test_zeros_bad_channels(paper_lin, inputs, outputs):
    with pytest.raises(InputError):
        transmission_zeros(paper_lin, inputs, outputs)


# --- sensitivity ------------------------------------------------------------------------------

def _fd_eigs(family, i, h=1e-4):
    """Central differences of the eigenvalues in k_i. A is affine in k, so the truncation error is
    small even at h = 1e-4, and the round-off, about eps |A| / h (|A| ~ 1e4 at the Mach 8 trim), is
    1e-8 there: at h = 1e-6 it reached the tests' 1e-8 tolerance on the phugoid pair (0.57 of it
    with one trim's round-off, over it with another's)."""
    base = classify_modes(family.linear(np.ones(3))).eigenvalues
    kp, km = np.ones(3), np.ones(3)
    kp[i] += h
    km[i] -= h
    ep = match(base, np.linalg.eigvals(family.linear(kp).A))
    em = match(base, np.linalg.eigvals(family.linear(km).A))
    return base, (ep - em) / (2 * h)


@pytest.mark.parametrize("kind", ["paper", "nonlinear"])
def test_first_order_eigenvalue_derivatives_match_finite_differences(paper_model, paper_vehicle, kind):
    fam = paper_point_family(paper_model, paper_vehicle.nominal, kind=kind)
    lin = fam.linear(np.ones(3))
    dA, _ = fam.derivative(np.ones(3))
    _w, dw = eigenvalue_derivatives(lin.A, dA)
    for i in range(3):
        base, fd = _fd_eigs(fam, i)
        for j, s in enumerate(base):
            if abs(s) < 1e-9:
                continue  # the structural zero stays at zero
            assert abs(dw[i, j] - fd[j]) <= 1e-5 * max(1.0, abs(fd[j])), (i, s, dw[i, j], fd[j])


def test_first_order_at_the_trim_matches_finite_differences(atm, level):
    fam = family_at_trim(atm, level, kind="nonlinear")
    _w, dw = eigenvalue_derivatives(fam.linear(np.ones(3)).A, fam.derivative(np.ones(3))[0])
    for i in range(3):
        _, fd = _fd_eigs(fam, i)
        np.testing.assert_allclose(dw[i], fd, rtol=1e-5, atol=1e-8)


def test_scale_jacobian_is_the_derivative_of_A(atm, level):
    """dA/dk by AD against central differences of the exact Jacobian."""
    fn = scale_jacobian_function(atm)
    dA = np.asarray(fn(level.x, level.u, level.p)[0]).reshape(7, 7, 3, order="F")
    for i in range(3):
        kp, km = np.array(level.p, dtype=float), np.array(level.p, dtype=float)
        kp[len(kp) - 3 + i] += 1e-6
        km[len(km) - 3 + i] -= 1e-6
        fd = (hsv.jacobian_model(atm, level.x, level.u, kp).A
              - hsv.jacobian_model(atm, level.x, level.u, km).A) / 2e-6
        np.testing.assert_allclose(dA[:, :, i], fd, rtol=1e-5, atol=1e-7 * np.abs(fd).max())


def test_zero_derivatives_match_finite_differences(paper_model, paper_vehicle):
    fam = paper_point_family(paper_model, paper_vehicle.nominal, kind="paper")
    res = force_sensitivity(fam, (1.0 + 1e-5, 1.0, 1.0), channel=("delta", "nz"), x_cg_ft=paper_vehicle.geometry.x_cg)
    finite = [j for j, z in enumerate(res.zeros.zeros) if not z.at_origin]
    for j in finite:
        z0, z1 = res.zeros.values[j], res.scaled_zeros[j]
        fd = (z1 - z0) / 1e-5
        assert abs(res.zero_derivatives[0, j] - fd) <= 1e-3 * max(1e-3, abs(fd)), (z0, fd)


def test_small_change_re_evaluated_equals_first_order(paper_model, paper_vehicle):
    fam = paper_point_family(paper_model, paper_vehicle.nominal, kind="nonlinear")
    res = force_sensitivity(fam, (1.0, 1.0 + 1e-6, 1.0))
    for r in res.rows:
        assert r.change_percent == pytest.approx(r.first_order_percent, rel=1e-3, abs=1e-9), r


def test_ten_percent_aero_at_the_papers_point(paper_model, paper_vehicle):
    """The exact figures the note quotes (paper A_ss): far from the paper's 34 / 14 / 50 %."""
    res = force_sensitivity(paper_point_family(paper_model, paper_vehicle.nominal), (0.9, 1.0, 1.0))
    assert res.row("pitch/short period frequency").change_percent == pytest.approx(-5.89, abs=0.01)
    assert res.row("elastic bending frequency").change_percent == pytest.approx(0.936, abs=0.01)
    assert res.row("elastic bending damping ratio").change_percent == pytest.approx(-4.01, abs=0.01)


def test_retrim_moves_the_operating_point(atm, level):
    held = force_sensitivity(family_at_trim(atm, level, kind="nonlinear"), (0.9, 1.0, 1.0), channel=None)
    moved = force_sensitivity(family_at_trim(atm, level, kind="nonlinear", retrim=True), (0.9, 1.0, 1.0),
                              channel=None)
    q = "pitch/short period frequency"
    assert moved.retrim and not held.retrim
    assert moved.row(q).change_percent != pytest.approx(held.row(q).change_percent, abs=0.5)
    assert moved.row(q).first_order_percent == pytest.approx(held.row(q).first_order_percent, rel=1e-12)


def test_a_retrim_keeps_the_trims_own_vehicle_parameters(atm, level):
    """A trim whose p moves the mass centre re-trims with it: a hair away from k = 1 the re-trimmed
    model is the trim's own (not the case's mass centre's); the paper's model (the case's vehicle)
    refuses it."""
    tp = hsv.require_converged(hsv.trim(atm, level.condition, params={"x_cg": 88.0}))
    fam = family_at_trim(atm, tp, kind="nonlinear", retrim=True)
    own = fam.linear(np.ones(3)).A
    np.testing.assert_allclose(fam.linear(np.array([1.0 + 1e-9, 1.0, 1.0])).A, own, rtol=1e-6, atol=1e-8)
    assert not np.allclose(own, family_at_trim(atm, level).linear(np.ones(3)).A, rtol=1e-4)
    with pytest.raises(InputError, match="the paper's linear model is the case's vehicle"):
        family_at_trim(atm, tp, kind="paper")


@settings(max_examples=25, deadline=None)
@given(st.dictionaries(st.sampled_from(["aero", "thrust", "exhaust", "wing"]),
                       st.floats(allow_nan=True, allow_infinity=True), max_size=3))
def test_scale_vector_validates(scales):
    ok = all(n in ("aero", "thrust", "exhaust") and math.isfinite(v) and v > 0 for n, v in scales.items())
    if ok:
        k = scale_vector(scales)
        assert all(k[["aero", "thrust", "exhaust"].index(n)] == v for n, v in scales.items())
    else:
        with pytest.raises(InputError):
            scale_vector(scales)


def test_package_paper_figures_equal_the_test_reference():
    assert paper.TABLE5 == TABLE5
    assert paper.FIG6 == FIG6
