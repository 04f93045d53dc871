"""rkfixed is classical RK4 (as Mathcad's) and converges at fourth order."""

import numpy as np
import pytest

from drivetrain_sim.sizing.paper import figure4_derivative, paper_drivetrain
from drivetrain_sim.sizing.rkfixed import rkfixed
from drivetrain_sim.core.simulator import Simulator


def test_one_step_is_the_rk4_polynomial():
    """On y' = λy one step multiplies y by 1 + z + z²/2 + z³/6 + z⁴/24, z = λh."""
    lam, h = -3.0, 0.1
    u = rkfixed([1.0], 0.0, h, 1, lambda t, y: lam * y)
    z = lam * h
    assert u[1, 1] == pytest.approx(1 + z + z ** 2 / 2 + z ** 3 / 6 + z ** 4 / 24, rel=1e-15)
    assert u.shape == (2, 2) and u[1, 0] == h


def test_result_matrix_is_mathcads():
    """Return npoints + 1 rows: the abscissa in column 0, then y0, y1, … in columns 1.."""
    u = rkfixed([0.0, 1.0], 0.0, 2.0, 8, lambda t, y: np.array([y[1], -y[0]]))
    assert u.shape == (9, 3)
    np.testing.assert_allclose(u[:, 0], np.linspace(0.0, 2.0, 9), rtol=1e-15)
    np.testing.assert_allclose(u[:, 1], np.sin(u[:, 0]), atol=2e-4)


def test_figure4_program_converges_at_fourth_order_to_the_exact_solution():
    """Halving the step divides the error at t = 1 s by 2⁴ (order within ±0.4)."""
    exact = Simulator(paper_drivetrain(True), step=1e-3)
    exact.run(1000)
    errors = []
    for n in (8000, 16000, 32000):
        u = rkfixed(np.zeros(6), 0.0, 1.0, n, figure4_derivative(True))
        errors.append(np.max(np.abs(u[-1, 1:] - exact.y)))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(orders - 4.0) < 0.4), orders
