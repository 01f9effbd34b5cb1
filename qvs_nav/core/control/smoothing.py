"""The smooth interval penalty of section 2.3.2: g, h_k and O (eqs. 10-13)."""
import numpy as np


def h(x, k: float):
    """h_k(x) = arctan(k pi x) / pi + 1/2 (eq. 11): a smooth step from 0 to 1 at x = 0."""
    return np.arctan(k * np.pi * np.asarray(x, float)) / np.pi + 0.5


def g(x, k: float):
    """g(x) = x^2 h_k(x) / 2 (eq. 11): zero for x << 0, the parabola x^2 / 2 for x >> 0."""
    x = np.asarray(x, float)
    return 0.5 * x * x * h(x, k)


def O(x, k: float):  # noqa: E743 - the paper's name
    """O(x) = k x^2 / (2 (1 + k^2 pi^2 x^2)) (eq. 13), so that g'(x) = x h_k(x) + O(x)."""
    x = np.asarray(x, float)
    return k * x * x / (2.0 * (1.0 + (k * np.pi * x) ** 2))


def g_prime(x, k: float):
    """dg/dx = x h_k(x) + O(x)."""
    x = np.asarray(x, float)
    return x * h(x, k) + O(x, k)


def interval_penalty(x, low, high, k: float):
    """V(x) = g(x - high) + g(low - x) (eqs. 10 and 18): near zero inside [low, high]."""
    return g(np.asarray(x, float) - high, k) + g(low - np.asarray(x, float), k)


def interval_gradient(x, low, high, k: float):
    """dV/dx = (x - high) h(x - high) + O(x - high) + (x - low) h(low - x) - O(low - x) (eqs. 12, 19)."""
    x = np.asarray(x, float)
    return (x - high) * h(x - high, k) + O(x - high, k) + (x - low) * h(low - x, k) - O(low - x, k)
