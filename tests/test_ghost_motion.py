"""The ghost-refresh copy kernels against NumPy indexing: motion and resting flag."""
import numpy as np

from pardem.ghost_motion import pack_motion, unpack_motion


def test_pack_then_unpack_copies_the_motion_rows():
    rng = np.random.default_rng(3)
    x, v, w = (rng.normal(size=(50, 3)) for _ in range(3))
    idx = np.array([7, 0, 49, 7, 12], np.int64)
    rest = rng.integers(-2, 5, 50).astype(np.int32)
    buf = np.full((len(idx), 10), np.nan)
    pack_motion(x, v, w, rest, idx, buf)
    np.testing.assert_array_equal(buf, np.hstack((x[idx], v[idx], w[idx], rest[idx, None])))
    x2, v2, w2 = (np.zeros((60, 3)) for _ in range(3))
    rest2 = np.zeros(60, np.int32)
    unpack_motion(buf, 52, x2, v2, w2, rest2)
    np.testing.assert_array_equal(rest2[52:57], rest[idx])
    np.testing.assert_array_equal(x2[52:57], x[idx])
    np.testing.assert_array_equal(v2[52:57], v[idx])
    np.testing.assert_array_equal(w2[52:57], w[idx])
    assert not x2[:52].any() and not x2[57:].any()
