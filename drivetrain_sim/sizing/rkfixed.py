"""
Mathcad's rkfixed: classical fourth-order Runge–Kutta with a fixed step.

The paper's Figure 4 program calls ``U := rkfixed(y, 0, 1, 200, G)``; this is
that function, so the program can be run as printed.
"""

import numpy as np


def rkfixed(y0, x1, x2, npoints, derivative):
    """
    Integrate y' = derivative(x, y) from x1 to x2 in npoints equal RK4 steps.

    Returns Mathcad's matrix: npoints + 1 rows, column 0 the abscissa x,
    columns 1.. the components of y (so U<1> is y0, U<3> is y2, U<5> is y4).
    """
    h = (x2 - x1) / npoints
    y = np.array(y0, dtype=float)
    out = np.empty((npoints + 1, y.size + 1))
    out[0, 0], out[0, 1:] = x1, y
    for k in range(npoints):
        x = x1 + k * h
        k1 = np.asarray(derivative(x, y), dtype=float)
        k2 = np.asarray(derivative(x + h / 2, y + h / 2 * k1), dtype=float)
        k3 = np.asarray(derivative(x + h / 2, y + h / 2 * k2), dtype=float)
        k4 = np.asarray(derivative(x + h, y + h * k3), dtype=float)
        y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out[k + 1, 0], out[k + 1, 1:] = x1 + (k + 1) * h, y
    return out
