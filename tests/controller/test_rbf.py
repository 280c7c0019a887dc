"""RBF layer, eq. (8)-(10) of the paper."""

import numpy as np
import pytest

from remus_cosim.controller.rbf import RbfLayer, channel_input, paper_centres


def test_activation_is_the_gaussian_of_eq8():
    c = np.array([[0.0, 1.0], [0.0, -1.0]])
    layer = RbfLayer(c, [1.0, 2.0])
    x = np.array([0.5, 0.5])
    expected = np.exp(-np.array([0.5, 0.25 + 2.25]) / (2 * np.array([1.0, 4.0])))
    np.testing.assert_allclose(layer.activations(x), expected, rtol=1e-15)
    assert layer.output(np.array([2.0, -1.0]), x) == pytest.approx(2 * expected[0] - expected[1])


def test_any_number_of_nodes_and_scalar_width():
    layer = RbfLayer(paper_centres(np.linspace(-1, 1, 11)), 0.3)
    assert layer.n_nodes == 11 and layer.n_in == 2
    h = layer.activations(np.zeros(2))
    assert h.shape == (11,) and h[5] == 1.0


def test_paper_widths_make_the_gaussians_nearly_constant():
    # the honest remark of docs/controller.md: centres within +/-0.075, b = 1 or 3
    layer = RbfLayer(paper_centres(0.05 * np.array([-1.5, -1, -0.5, 0, 0.5, 1, 1.5])), 1.0)
    h = layer.activations(np.array([0.1, -0.2]))
    assert h.min() > 0.96


def test_bad_input_names_the_problem():
    with pytest.raises(ValueError, match="widths"):
        RbfLayer(np.zeros((2, 3)), [1.0, 2.0])
    with pytest.raises(ValueError, match="positive"):
        RbfLayer(np.zeros((2, 3)), -1.0)
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        RbfLayer(np.zeros((2, 3)), 1.0).activations(np.zeros(3))
    with pytest.raises(ValueError, match="rbf_input"):
        channel_input("xyz", 0.0, 0.0)


def test_full_input_is_normalised():
    x = channel_input("full", 1.0, 2.0, 3.0, 4.0, 5.0, scale=[1, 2, 3, 4, 5])
    np.testing.assert_array_equal(x, np.ones(5))
    np.testing.assert_array_equal(channel_input("e_de", 1.0, 2.0), [1.0, 2.0])


def test_grid_centres_span_the_plane():
    from remus_cosim.controller.rbf import grid_centres

    c = grid_centres(-1.5, 1.5, 7)
    assert c.shape == (2, 49)
    assert c.min() == -1.5 and c.max() == 1.5
    assert len({tuple(col) for col in c.T}) == 49
    with pytest.raises(ValueError, match="hi > lo"):
        grid_centres(1.0, -1.0, 3)


def test_batch_activations_equal_single_ones():
    layer = RbfLayer(paper_centres(np.linspace(-1, 1, 5)), [0.5, 1, 2, 1, 0.5])
    X = np.array([[0.1, -0.3], [2.0, 1.0], [0.0, 0.0]])
    np.testing.assert_allclose(layer.activations_batch(X),
                               [layer.activations(x) for x in X], rtol=1e-15)
