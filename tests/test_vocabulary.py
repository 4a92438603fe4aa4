"""The shared vocabulary: the cross-product matrix."""

import numpy as np

from upright_cli.vocabulary import skew


def test_skew_is_the_cross_product_exactly_for_any_batch_shape():
    rng = np.random.default_rng(0)
    for shape in [(3,), (5, 3), (4, 7, 3)]:
        a, b = rng.standard_normal(shape), rng.standard_normal(shape)
        S = skew(a)
        assert S.shape == shape[:-1] + (3, 3)
        np.testing.assert_allclose((S @ b[..., None])[..., 0], np.cross(a, b), rtol=0, atol=1e-15)
        np.testing.assert_array_equal(S, -np.swapaxes(S, -1, -2))  # antisymmetric, zero diagonal
        upper = np.stack([S[..., 2, 1], S[..., 0, 2], S[..., 1, 0]], axis=-1)
        np.testing.assert_array_equal(upper, a)  # the entries are a's own, not rounded
