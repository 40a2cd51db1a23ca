"""Shared fixtures.

``paper_vehicle_reference`` is the paper's case built directly from the printed numbers
(Chavez & Schmidt 1994, "Numerical Results"; gamma = 1.43 and the geometry derived from
L, tau1, tau2 as docs/model/00-summary.md §6 establishes).  It is the test oracle for the case
file, not a second source for the product.
"""

from __future__ import annotations

import math

import pytest
from cli_run import Run

from hsv_casadi.case_file import load_case
from hsv_casadi.cli import main
from hsv_casadi.derivatives import stability_derivatives
from hsv_casadi.flight import FlightCondition
from hsv_casadi.model.shared import shared_model
from hsv_casadi.parameters import (
    Controls,
    ElasticMode,
    Engine,
    EvaluationPoint,
    Freestream,
    Gas,
    Geometry,
    MassProperties,
    Vehicle,
)
from hsv_casadi.trim import Trimmer

DEG = math.pi / 180.0


def build_paper_vehicle_reference() -> Vehicle:
    return Vehicle(
        name="chavez_schmidt_1994",
        geometry=Geometry(length=150.0, tau1=14.0 * DEG, tau2=20.0 * DEG, x_cg=90.0, z_cg=11.25,
                          x_cs=-52.5, z_cs=-11.25, S_cs=22.5),
        mass=MassProperties(mass=500.0, Iyy=1.0e6, g=32.2),
        elastic=ElasticMode(m_bar=40.0, omega=18.0, zeta=0.02, dtau1=DEG, dtau2=DEG),
        gas=Gas(gamma=1.43, C_pN=2.0, R=1716.0),
        engine=Engine(A_N=6.35, A_e=8.88),
        nominal=EvaluationPoint(
            freestream=Freestream(mach=8.0, pressure=44.95, temperature=396.36, velocity=7820.45),
            alpha=-2.0 * DEG,
            controls=Controls(delta=30.02 * DEG, A_D=0.1482, T0=2000.0),
        ),
        altitude=85000.0,
    )


@pytest.fixture(scope="session")
def paper_vehicle_reference() -> Vehicle:
    return build_paper_vehicle_reference()


@pytest.fixture(scope="session")
def paper_vehicle() -> Vehicle:
    """The shipped case file of the paper's vehicle."""
    return load_case("chavez_schmidt_1994")


@pytest.fixture(scope="session")
def paper_model(paper_vehicle):
    """The fixed-freestream model graph of the paper's vehicle, built once per session: the
    process's model of the case (``shared_model``), which the in-process command line uses too."""
    return shared_model(paper_vehicle, freestream="fixed")


@pytest.fixture(scope="session")
def paper_derivatives(paper_model, paper_vehicle):
    return stability_derivatives(paper_model, paper_vehicle.nominal)


@pytest.fixture
def cli(capsys):
    """Run the CLI in-process; returns exit code, stdout and stderr as captured by capsys."""

    def run(*argv: str):
        capsys.readouterr()
        code = main(list(argv))
        out, err = capsys.readouterr()
        return Run(code, out, err)

    return run


@pytest.fixture(scope="session")
def paper_atm_model(paper_vehicle):
    """The atmosphere-mode model graph of the paper's vehicle, built once per session: the
    process's model of the case (``shared_model``), which the in-process command line uses too."""
    return shared_model(paper_vehicle, freestream="atmosphere")


#: The trim envelope of the tests: Mach 5-12 x 60/75/90/110 kft (28 points).
ENVELOPE = tuple((M, h) for M in (5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 12.0) for h in (60e3, 75e3, 90e3, 110e3))


@pytest.fixture(scope="session")
def envelope(paper_atm_model):
    """Default (min-control, level) trims at every ENVELOPE point, computed once per session."""
    trimmer = Trimmer(paper_atm_model)
    return {(m, h): trimmer.trim(FlightCondition.from_mach_altitude(m, h)) for m, h in ENVELOPE}
