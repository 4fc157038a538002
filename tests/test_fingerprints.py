"""The package's numbers are those recorded before its layout changed (``tests/data/fingerprints.npz``).

The record was written by ``python tests/fingerprint_cases.py`` at commit a935cd9, the last commit of the flat
layout.  On a host like the recording one (same machine type, SIMD flags, NumPy and Warp) every array must be
equal bit for bit; elsewhere the last bits of NumPy's and the compiled kernels' rounding may differ, and the
arrays must agree to 1e-9 relative (a changed formula or step moves them by far more).
"""

import numpy as np
import pytest

from . import fingerprint_cases as fp


@pytest.fixture(scope="module")
def fresh():
    return fp.cases()


@pytest.fixture(scope="module")
def record():
    with np.load(fp.RECORD) as data:
        return {k: data[k] for k in data.files}


def test_the_same_arrays_are_fingerprinted(fresh, record):
    assert sorted(fresh) == sorted(k for k in record if k != "__host__")


def test_every_number_is_the_recorded_one(fresh, record):
    same_host = str(record["__host__"]) == fp.host()
    for name, want in record.items():
        if name == "__host__":
            continue
        got = fresh[name]
        assert got.shape == want.shape and got.dtype == want.dtype, name
        if same_host or want.dtype.kind != "f":
            np.testing.assert_array_equal(got, want, err_msg=name, strict=True)
        else:
            np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12, equal_nan=True, err_msg=name)
