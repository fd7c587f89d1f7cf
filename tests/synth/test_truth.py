import numpy as np
import pytest

from reach.synth.truth import interp_at


def test_interp_matches_numpy_per_column_and_clamps():
    rng = np.random.default_rng(0)
    grid = np.cumsum(rng.uniform(0.1, 0.3, 20))
    values = rng.normal(size=(20, 4, 3))
    times = rng.uniform(grid[0] - 0.5, grid[-1] + 0.5, 17)
    out = interp_at(grid, values, times)
    assert out.shape == (17, 4, 3)
    for a in range(4):
        for b in range(3):
            np.testing.assert_allclose(out[:, a, b], np.interp(times, grid, values[:, a, b]), atol=1e-12)


def test_interp_rejects_a_bad_grid():
    with pytest.raises(ValueError, match="grid"):
        interp_at(np.array([0.0, 0.0, 1.0]), np.zeros((3, 2)), 0.5)
    with pytest.raises(ValueError, match="values"):
        interp_at(np.array([0.0, 1.0]), np.zeros((3, 2)), 0.5)
