"""The code-generation cache on a bad disk and over time: a damaged (truncated) cached library is
named, discarded and compiled again instead of crashing the process when loaded; the cache stays
under its size bound, least recently used first; ``cache_info`` and ``clear_cache`` see it all."""

from __future__ import annotations

import os

import casadi as ca
import numpy as np
import pytest

from hsv_casadi import codegen

pytestmark = pytest.mark.skipif(codegen.find_compiler() is None, reason="needs a C compiler")


def _function(k: float) -> ca.Function:
    x = ca.SX.sym("x", 3)
    return ca.Function(f"tiny_{int(k)}", [x], [ca.sin(x) * k + ca.sumsqr(x)])


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("HSV_CASADI_CACHE", str(tmp_path / "cache"))
    codegen.clear_loaded()
    yield tmp_path / "cache"
    codegen.clear_loaded()


def test_a_truncated_library_is_named_discarded_and_rebuilt(cache, capsys):
    fn = _function(2.0)
    lib = codegen.library_for(fn)
    assert lib is not None and codegen._intact(lib)
    size = lib.stat().st_size
    with open(lib, "r+b") as fh:  # a disk that filled up while it was copied, say
        fh.truncate(size // 3)
    codegen.clear_loaded()
    capsys.readouterr()
    fast = codegen.compiled(fn)
    assert fast.class_name() == "External"
    err = capsys.readouterr().err
    assert f"the cached library {lib} is damaged" in err and "compiling it again" in err
    assert lib.stat().st_size == size and codegen._intact(lib)
    x = np.array([0.1, -0.2, 0.3])
    np.testing.assert_allclose(np.asarray(fast(x)).ravel(), np.asarray(fn(x)).ravel(), rtol=1e-15)


def test_a_library_without_its_checksum_is_rebuilt(cache):
    fn = _function(3.0)
    lib = codegen.library_for(fn)
    assert lib is not None
    os.unlink(lib.with_name(lib.name + ".sha256"))
    codegen.clear_loaded()
    assert codegen.library_for(fn) == lib and codegen._intact(lib)


def test_the_cache_stays_under_its_bound_least_recently_used_first(cache, monkeypatch):
    first = codegen.library_for(_function(1.0))
    assert first is not None
    size = first.stat().st_size
    monkeypatch.setenv("HSV_CASADI_CACHE_MAX_MB", str(2.5 * size / 2**20))  # room for two and a half
    os.utime(first, (1.0, first.stat().st_mtime))  # long unused
    libs = [codegen.library_for(_function(k)) for k in (4.0, 5.0)]
    info = codegen.cache_info()
    assert info["libraries"] == 2 and info["bytes"] <= info["limit_bytes"]
    assert not first.exists() and all(lib is not None and lib.exists() for lib in libs)


def test_cache_info_and_clear(cache):
    for k in (6.0, 7.0):
        codegen.library_for(_function(k))
    info = codegen.cache_info()
    assert info["directory"] == str(cache) and info["libraries"] == 2 and info["bytes"] > 0
    assert codegen.clear_cache() == 2
    assert codegen.cache_info()["libraries"] == 0 and not list(cache.glob("*.sha256"))


@pytest.mark.parametrize("text", ["", "garbage", "nan", "-5", "0", "inf"])
def test_a_bad_size_bound_falls_back_to_the_default(monkeypatch, text):
    monkeypatch.setenv("HSV_CASADI_CACHE_MAX_MB", text)
    assert codegen.cache_limit() == int(codegen.DEFAULT_CACHE_MB * 2**20)


def test_the_cache_command_shows_and_clears(cache, cli):
    import json

    codegen.library_for(_function(8.0))
    run = cli("cache", "--format", "json")
    assert run.code == 0, run.err
    info = json.loads(run.out)
    assert info["directory"] == str(cache) and info["libraries"] == 1 and info["size_bytes"] > 0
    run = cli("cache", "--clear")
    assert run.code == 0 and "removed" in run.out and "1 libraries" in run.out
    assert codegen.cache_info()["libraries"] == 0
