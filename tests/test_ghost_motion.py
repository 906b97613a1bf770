"""The ghost-refresh copy kernels against NumPy indexing."""
import numpy as np

from pardem.ghost_motion import pack_motion, unpack_motion


def test_pack_then_unpack_copies_the_motion_rows():
    rng = np.random.default_rng(3)
    x, v, w = (rng.normal(size=(50, 3)) for _ in range(3))
    idx = np.array([7, 0, 49, 7, 12], np.int64)
    buf = np.full((len(idx), 9), np.nan)
    pack_motion(x, v, w, idx, buf)
    np.testing.assert_array_equal(buf, np.hstack((x[idx], v[idx], w[idx])))
    x2, v2, w2 = (np.zeros((60, 3)) for _ in range(3))
    unpack_motion(buf, 52, x2, v2, w2)
    np.testing.assert_array_equal(x2[52:57], x[idx])
    np.testing.assert_array_equal(v2[52:57], v[idx])
    np.testing.assert_array_equal(w2[52:57], w[idx])
    assert not x2[:52].any() and not x2[57:].any()
