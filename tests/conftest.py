from nullspot.parallel import limit_blas_threads

limit_blas_threads(1)  # before numpy loads its BLAS: as the command line runs (its threads doubled the suite's time on 2 cores)

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import nullspot as ns  # noqa: E402


@pytest.fixture(scope="session")
def multi75():
    return ns.preset("multi75e-g")


@pytest.fixture(scope="session")
def multi75_undamped(multi75):
    return multi75.replace(air_damping=0.0)


def first_root(bm, f_lo, f_hi, n=400):
    """First sign change of the undamped determinant in [f_lo, f_hi], refined with brentq."""
    from scipy.optimize import brentq

    f = np.linspace(f_lo, f_hi, n)
    d = bm.determinant(2 * np.pi * f).real
    i = np.nonzero(np.sign(d[1:]) != np.sign(d[:-1]))[0]
    assert i.size, "no eigenfrequency in the bracket"
    i = i[0]
    return brentq(lambda ff: bm.determinant(2 * np.pi * ff).real, f[i], f[i + 1], xtol=1e-12, rtol=1e-15)


@pytest.fixture
def file_reads(monkeypatch):
    """``count(module, *names)`` wraps each reader ``module.name(path, ...)`` so that it counts its
    calls by file name into the returned :class:`collections.Counter` (undone after the test)."""
    import collections
    from pathlib import Path

    reads: collections.Counter = collections.Counter()

    def counted(fn):
        def wrapper(path, *a, **k):
            reads[Path(path).name] += 1
            return fn(path, *a, **k)
        return wrapper

    def count(module, *names):
        for name in names:
            monkeypatch.setattr(module, name, counted(getattr(module, name)))
        return reads

    return count
