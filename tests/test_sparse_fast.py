"""The per-call shortcuts of the small-scene fast path equal what they replace."""

import numpy as np
import pytest
import scipy.sparse as sp

from wcm_core import sparse_fast
from wcm_core.registry import FieldRegistry
from wcm_core.tolerance import norm2


def test_trusted_csr_and_csc_equal_scipys_construction():
    A = sp.random(40, 30, density=0.2, format="csr", random_state=3)
    B = sparse_fast.csr(A.data.copy(), sparse_fast.index_array(A.indices.astype(np.int64)),
                        sparse_fast.index_array(A.indptr.astype(np.int64)), A.shape)
    assert type(B) is type(A) and B.shape == A.shape and B.indices.dtype == A.indices.dtype
    assert (abs(B - A)).max() == 0.0
    x = np.linspace(0.0, 1.0, 30)
    assert np.array_equal(B @ x, A @ x)
    C = A.tocsc()
    D = sparse_fast.csc(C.data, C.indices, C.indptr, C.shape)
    assert D.format == "csc" and np.array_equal(D.toarray(), A.toarray())


def test_shared_index_arrays_are_read_only():
    idx = sparse_fast.index_array(np.array([2, 0, 1]))
    assert idx.dtype == np.int32 and not idx.flags.writeable
    M = sparse_fast.csr(np.ones(3), idx, sparse_fast.index_array([0, 3]), (1, 3))
    with pytest.raises(ValueError):
        M.sort_indices()        # unsorted row: would permute the shared array in place


@pytest.mark.parametrize("a, b", [
    (np.arange(4.0), np.arange(4.0)), (np.arange(4.0), np.arange(5.0)),
    (np.zeros((2, 2)), np.zeros(4)), (np.array([1.0, np.nan]), np.array([1.0, np.nan])),
    (np.array([1, 2]), np.array([1.0, 2.0])), (np.arange(3.0), None)])
def test_same_array_is_array_equal(a, b):
    assert sparse_fast.same_array(a, b) == np.array_equal(a, b)


def test_norm2_is_bitwise_numpys_norm():
    rng = np.random.default_rng(1)
    for v in (rng.standard_normal(1000) * 1e-7, rng.standard_normal((50, 3)), np.zeros(0),
              rng.standard_normal((6, 4))[:, 1]):
        assert norm2(v) == float(np.linalg.norm(v))


def test_first_nonfinite_names_the_first_bad_field():
    r = FieldRegistry(3, 1)
    for name in ("a", "b", "c"):
        r.declare(name, "node", (), "1", "m")
        r.publish(name, np.zeros(3), "m")
    assert r.first_nonfinite() is None
    r.publish("c", np.array([0.0, np.inf, 0.0]), "m")
    r.publish("b", np.array([np.nan, 0.0, 0.0]), "m")
    assert r.first_nonfinite().name == "b"
    r.publish("b", np.full(3, 1e308), "m")     # the sum overflows, the entries are finite
    assert r.first_nonfinite().name == "c"


def test_registry_read_follows_publish_and_stays_read_only():
    r = FieldRegistry(2, 1)
    r.declare("p", "node", (), "MPa", "flow")
    r.publish("p", np.array([1.0, 2.0]), "flow")
    v = r.read("p")
    assert not v.flags.writeable and r.read("p") is v
    r.publish("p", np.array([3.0, 4.0]), "flow")
    assert np.array_equal(r.read("p"), [3.0, 4.0]) and np.array_equal(v, [1.0, 2.0])
    r.restore({"p": np.array([5.0, 6.0])})
    assert np.array_equal(r.get("p"), [5.0, 6.0]) and not r.get("p").flags.writeable
