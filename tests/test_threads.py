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
    has its count back, also after holds from several threads taken as the package takes them
    (under its lock), and a child forked inside a hold starts outside it. The counts start at 2
    here, so a hold that did nothing would show."""
    threadpoolctl = pytest.importorskip("threadpoolctl")
    import os

    from hsv_casadi.mpc.blas import single_threaded_blas
    from hsv_casadi.threads import LOCK

    libraries = [lib for lib in threadpoolctl.ThreadpoolController().lib_controllers if lib.user_api == "blas"]
    if not libraries:
        pytest.skip("no BLAS library found by threadpoolctl")
    original = [lib.get_num_threads() for lib in libraries]

    def counts():
        return [lib.get_num_threads() for lib in libraries]

    try:
        for lib in libraries:
            lib.set_num_threads(2)
        two, one = [2] * len(libraries), [1] * len(libraries)
        with single_threaded_blas():
            with single_threaded_blas():
                assert counts() == one
            assert counts() == one
        assert counts() == two

        def held(_):  # (what OpenBLAS reports inside, in a pool's thread, is not reliable)
            with LOCK, single_threaded_blas(), single_threaded_blas():
                return None

        with ThreadPoolExecutor(4) as pool:
            list(pool.map(held, range(16)))
        assert counts() == two
        if hasattr(os, "fork"):
            with single_threaded_blas():
                pid = os.fork()
            if pid == 0:  # the child, past the hold it was forked in: outside it; its own hold works
                ok = counts() == two
                with single_threaded_blas():
                    ok = ok and counts() == one
                os._exit(0 if ok and counts() == two else 1)
            assert os.waitpid(pid, 0)[1] == 0
            assert counts() == two
    finally:
        for lib, n in zip(libraries, original, strict=True):
            lib.set_num_threads(n)
