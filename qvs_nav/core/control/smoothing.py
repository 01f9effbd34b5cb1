"""The smooth interval penalty of section 2.3.2: g, h_k and O (eqs. 10-13)."""

import numpy as np


def h(x, k: float):
    """h_k(x) = arctan(k pi x) / pi + 1/2 (eq. 11): a smooth step from 0 to 1 at x = 0."""
    return _h(k * np.pi * np.asarray(x, float))


def _h(kpi_x):
    """h_k(x) from k pi x."""
    return np.arctan(kpi_x) / np.pi + 0.5


def g(x, k: float):
    """g(x) = x^2 h_k(x) / 2 (eq. 11): zero for x << 0, the parabola x^2 / 2 for x >> 0."""
    x = np.asarray(x, float)
    return 0.5 * x * x * h(x, k)


def O(x, k: float):  # noqa: E743 - the paper's name
    """O(x) = k x^2 / (2 (1 + k^2 pi^2 x^2)) (eq. 13), so that g'(x) = x h_k(x) + O(x)."""
    x = np.asarray(x, float)
    return _O(x, k * np.pi * x, k)


def _O(x, kpi_x, k: float):
    """O(x) from x and k pi x."""
    return k * x * x / (2.0 * (1.0 + kpi_x**2))


def g_prime(x, k: float):
    """dg/dx = x h_k(x) + O(x)."""
    x = np.asarray(x, float)
    return x * h(x, k) + O(x, k)


def interval_penalty(x, low, high, k: float):
    """V(x) = g(x - high) + g(low - x) (eqs. 10 and 18): near zero inside [low, high]."""
    return interval(x, low, high, k)[0]


def interval_gradient(x, low, high, k: float):
    """dV/dx = (x - high) h(x - high) + O(x - high) + (x - low) h(low - x) - O(low - x) (eqs. 12,
    19)."""
    return interval(x, low, high, k)[1]


def interval(x, low, high, k: float) -> tuple:
    """(V(x), dV/dx) of interval_penalty and interval_gradient together, h_k and k pi x
    evaluated once for both (the law needs both at every iteration). low and high broadcast
    against x. With x - low = -(low - x), dV/dx = g'(x - high) - g'(low - x)."""
    x = np.asarray(x, float)
    above, below = x - high, low - x
    kpi = k * np.pi
    kpi_above, kpi_below = kpi * above, kpi * below
    h_above, h_below = _h(kpi_above), _h(kpi_below)
    penalty = 0.5 * above * above * h_above + 0.5 * below * below * h_below
    gradient = (
        above * h_above - below * h_below + _O(above, kpi_above, k) - _O(below, kpi_below, k)
    )
    return penalty, gradient
