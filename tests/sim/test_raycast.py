import numpy as np

from lmslam.sim.raycast import cast_rays, line_of_sight, segment_min

RES, ORIGIN = 0.1, (-1.0, 2.0)


def _random_grid(seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).random((30, 40)) > 0.12


def _dense_cells(a: np.ndarray, b: np.ndarray, n: int = 20001) -> np.ndarray:
    """Brute force: (row, col) of the cells under n points evenly along a -> b."""
    s = np.linspace(0.0, 1.0, n)[:, None]
    p = (a + s * (b - a) - np.asarray(ORIGIN)) / RES
    return np.floor(p[:, ::-1]).astype(int)


def _brute_clear(mask: np.ndarray, a: np.ndarray, b: np.ndarray, include_end: bool) -> bool:
    cells = _dense_cells(a, b)
    if not include_end:
        cells = cells[~np.all(cells == cells[-1], axis=1)]
    h, w = mask.shape
    inside = (cells[:, 0] >= 0) & (cells[:, 0] < h) & (cells[:, 1] >= 0) & (cells[:, 1] < w)
    return bool(inside.all() and mask[cells[:, 0], cells[:, 1]].all())


def test_line_of_sight_matches_dense_sampling() -> None:
    mask = _random_grid()
    rng = np.random.default_rng(1)
    a = rng.uniform([-1.5, 1.5], [3.5, 5.5], (300, 2))  # some segments leave the grid
    b = a + rng.normal(0, 0.4, (300, 2))
    for include_end in (True, False):
        fast = line_of_sight(mask, RES, ORIGIN, a, b, include_end=include_end)
        brute = np.array([_brute_clear(mask, p, q, include_end) for p, q in zip(a, b, strict=True)])
        assert np.array_equal(fast, brute)
        assert 0.2 < fast.mean() < 0.8  # the case mixes clear and blocked segments


def test_a_ray_grazing_a_wall_corner_is_blocked() -> None:
    mask = np.ones((10, 10), dtype=bool)
    mask[5, 5] = False  # cell spans x, y in [0.5, 0.6) relative to the origin
    ox, oy = ORIGIN
    # Passes 0.001 m inside the cell's lower-left corner: a half-cell sampling step would jump it.
    a = np.array([[ox + 0.3, oy + 0.501 + 0.2]])
    b = np.array([[ox + 0.7, oy + 0.501 - 0.2]])
    assert not line_of_sight(mask, RES, ORIGIN, a, b)[0]
    # Just outside the corner it is clear.
    assert line_of_sight(mask, RES, ORIGIN, a - [0.0, 0.002], b - [0.0, 0.002])[0]


def test_end_cell_is_skipped_only_on_request() -> None:
    mask = np.ones((10, 10), dtype=bool)
    mask[5, 5] = False
    ox, oy = ORIGIN
    start, target = np.array([[ox + 0.15, oy + 0.55]]), np.array([[ox + 0.55, oy + 0.55]])
    assert not line_of_sight(mask, RES, ORIGIN, start, target)[0]
    assert line_of_sight(mask, RES, ORIGIN, start, target, include_end=False)[0]
    beyond = np.array([[ox + 0.85, oy + 0.55]])
    assert not line_of_sight(mask, RES, ORIGIN, start, beyond, include_end=False)[0]


def test_zero_length_segment_and_empty_input() -> None:
    mask = _random_grid()
    p = np.array([[0.05, 2.05]])
    assert line_of_sight(mask, RES, ORIGIN, p, p)[0] == mask[0, 10]
    assert line_of_sight(mask, RES, ORIGIN, np.zeros((0, 2)), np.zeros((0, 2))).shape == (0,)


def test_segment_min_matches_dense_sampling() -> None:
    values = np.random.default_rng(2).random((30, 40))
    rng = np.random.default_rng(3)
    a = rng.uniform([-0.9, 2.1], [2.9, 4.9], (100, 2))
    b = np.clip(a + rng.normal(0, 0.8, (100, 2)), [-0.99, 2.01], [2.99, 4.99])
    fast = segment_min(values, RES, ORIGIN, a, b)
    brute = [values[c[:, 0], c[:, 1]].min() for c in (_dense_cells(p, q) for p, q in zip(a, b, strict=True))]
    np.testing.assert_allclose(fast, brute)


def test_cast_rays_matches_dense_marching() -> None:
    mask = _random_grid(4)
    start = np.array([1.03, 3.47])  # off the grid lines, so its cell is unambiguous
    mask[tuple(np.floor((start[::-1] - np.asarray(ORIGIN)[::-1]) / RES).astype(int))] = True
    angles = np.random.default_rng(5).uniform(-np.pi, np.pi, 120)
    fast = cast_rays(mask, RES, ORIGIN, start, angles, 2.5)
    s = np.linspace(0.0, 2.5, 250001)
    for angle, r in zip(angles, fast, strict=True):
        p = start + s[:, None] * [np.cos(angle), np.sin(angle)]
        cells = np.floor((p - np.asarray(ORIGIN)) / RES).astype(int)[:, ::-1]
        h, w = mask.shape
        inside = (cells[:, 0] >= 0) & (cells[:, 0] < h) & (cells[:, 1] >= 0) & (cells[:, 1] < w)
        ok = np.zeros(len(p), dtype=bool)
        ok[inside] = mask[cells[inside, 0], cells[inside, 1]]
        expected = 2.5 if ok.all() else s[np.argmax(~ok)]
        assert abs(r - expected) < 2e-5
    assert fast.min() > 0 and fast.max() > 5 * fast.min()


def test_cast_rays_in_an_empty_square_room() -> None:
    # A 2 x 2 m room (cells 0.1 m) with walls of one cell: inner free area [0.1, 1.9]^2 around (1, 1).
    mask = np.zeros((20, 20), dtype=bool)
    mask[1:-1, 1:-1] = True
    ranges = cast_rays(mask, 0.1, (0.0, 0.0), np.array([1.0, 1.0]), np.array([0.0, np.pi / 2, np.pi]), 5.0)
    np.testing.assert_allclose(ranges, [0.9, 0.9, 0.9], atol=1e-9)
    diag = cast_rays(mask, 0.1, (0.0, 0.0), np.array([1.0, 1.0]), np.array([np.pi / 4]), 5.0)
    np.testing.assert_allclose(diag, [0.9 * np.sqrt(2)], atol=1e-9)
    assert cast_rays(mask, 0.1, (0.0, 0.0), np.array([1.0, 1.0]), np.array([0.0]), 0.5)[0] == 0.5


def test_a_segment_through_a_grid_corner_does_not_enter_the_cell_it_only_touches() -> None:
    # 1 m cells at the origin: (0.5, 1.5) -> (1.5, 0.5) passes exactly through the corner (1, 1), from cell
    # (row 1, col 0) to (row 0, col 1); cell (row 1, col 1) only touches the segment at that point
    mask = np.ones((3, 3), dtype=bool)
    mask[1, 1] = False
    a, b = np.array([[0.5, 1.5]]), np.array([[1.5, 0.5]])
    assert line_of_sight(mask, 1.0, (0.0, 0.0), a, b)[0]
    assert line_of_sight(mask, 1.0, (0.0, 0.0), b, a)[0]
    mask[1, 1], mask[0, 1] = True, False  # the cell it does enter blocks it
    assert not line_of_sight(mask, 1.0, (0.0, 0.0), a, b)[0]
