"""The public API from threads: trims and linearisations from 8 threads on one model, and models
built in threads, give the sequential results (docs/conventions.md, "Threads").

IPOPT with MUMPS and CasADi's graph construction are not reentrant; without the package's lock
these calls abort the interpreter ("free(): invalid pointer") or corrupt the heap.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import hsv_casadi as hsv

#: converging and failing points: combustor choked, exhaust over-expanded, a limit, trimmed
POINTS = [(5.0, 110e3), (10.0, 60e3), (12.0, 75e3), (8.0, 85e3), (6.0, 80e3), (9.0, 90e3), (7.0, 70e3),
          (11.0, 100e3)]


@pytest.fixture(scope="module")
def sequential(paper_vehicle):
    model = hsv.build_model(paper_vehicle, freestream="atmosphere")
    return [hsv.trim(model, hsv.FlightCondition.from_mach_altitude(m, h)) for m, h in POINTS]


def test_trims_from_eight_threads_on_one_model_equal_the_sequential_ones(paper_vehicle, sequential):
    model = hsv.build_model(paper_vehicle, freestream="atmosphere")  # a fresh one: the trimmer is built in a thread
    with ThreadPoolExecutor(8) as pool:
        for _ in range(2):
            threaded = list(pool.map(lambda mh: hsv.trim(model, hsv.FlightCondition.from_mach_altitude(*mh)),
                                     POINTS))
            assert [t.status for t in threaded] == [s.status for s in sequential]
            assert all(t.same_as(s) for t, s in zip(threaded, sequential, strict=True))
    assert {s.status for s in sequential} >= {"converged", "combustor-choked"}


def test_models_built_and_trimmed_one_per_thread(paper_vehicle, sequential):
    def build_and_trim(mh: tuple[float, float]) -> hsv.TrimPoint:
        model = hsv.build_model(paper_vehicle, freestream="atmosphere")
        return hsv.trim(model, hsv.FlightCondition.from_mach_altitude(*mh))

    with ThreadPoolExecutor(8) as pool:
        threaded = list(pool.map(build_and_trim, POINTS))
    assert all(t.same_as(s) for t, s in zip(threaded, sequential, strict=True))


def test_linearize_from_eight_threads_equals_sequential(paper_vehicle, sequential):
    model = hsv.build_model(paper_vehicle, freestream="atmosphere")
    converged = [s for s in sequential if s.converged]
    expected = [hsv.linearize(model, s) for s in converged]
    with ThreadPoolExecutor(8) as pool:
        got = list(pool.map(lambda tp: hsv.linearize(model, tp), converged * 8))
    for lin, ref in zip(got, expected * 8, strict=True):
        np.testing.assert_array_equal(lin.A, ref.A)
        np.testing.assert_array_equal(lin.B, ref.B)


def test_the_mpcs_single_blas_thread_holds_nested_and_restores_after_threads():
    """The controllers' steps hold BLAS to one thread (hsv_casadi.mpc.blas.single_threaded_blas):
    inside, nested too, every BLAS library reports one thread; once the last holder leaves, each
    has its own count back, also after holds from several threads at once (OpenBLAS does not
    reliably report a count set in another thread, so only the counts left behind are checked;
    the hold restores the counts found, not ones read in a thread, which could be its own 1)."""
    threadpoolctl = pytest.importorskip("threadpoolctl")
    from hsv_casadi.mpc.blas import single_threaded_blas

    def counts():
        return [lib.get_num_threads() for lib in threadpoolctl.ThreadpoolController().lib_controllers
                if lib.user_api == "blas"]

    before = counts()
    if not before:
        pytest.skip("no BLAS library found by threadpoolctl")
    with single_threaded_blas():
        with single_threaded_blas():
            assert counts() == [1] * len(before)
        assert counts() == [1] * len(before)
    assert counts() == before

    def held(_):
        with single_threaded_blas(), single_threaded_blas():
            return None

    for _ in range(3):
        with ThreadPoolExecutor(4) as pool:
            list(pool.map(held, range(16)))
        assert counts() == before
