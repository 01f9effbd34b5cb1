"""The tracker's compiled inner loops (numba): bilinear patch sampling and the per-point
inverse-compositional alignment with gain and bias compensation (Baker and Matthews, 2004).

tracking.AffineRefiner calls these; they are plain loops over points and patch pixels, compiled
once and cached beside the module, so that a frame's refinement costs what its arithmetic costs
rather than what numpy's small-array calls and copies cost. Sampling is exact bilinear
interpolation in double precision with the border replicated (cv2.remap's BORDER_REPLICATE,
without its 1/32-pixel position and 8-bit value quantization).
"""

import numpy as np
from numba import njit


@njit(cache=True, fastmath=True, inline="always")
def _bilinear(image, x, y):
    """The grey level of `image` at (x, y), its border replicated."""
    h, w = image.shape
    x = min(max(x, 0.0), w - 1.0)
    y = min(max(y, 0.0), h - 1.0)
    x0, y0 = int(x), int(y)
    x1, y1 = min(x0 + 1, w - 1), min(y0 + 1, h - 1)
    fx, fy = x - x0, y - y0
    top = image[y0, x0] * (1.0 - fx) + image[y0, x1] * fx
    bottom = image[y1, x0] * (1.0 - fx) + image[y1, x1] * fx
    return top * (1.0 - fy) + bottom * fy


@njit(cache=True, fastmath=True, nogil=True)
def _sample_one(image, affine, radius, out):
    """out (P,) <- the grey levels at A u + c of one warp (2, 3) over the square patch grid u of
    `radius` (P = (2 radius + 1)^2 offsets, x fastest); the border is clamped only for a patch
    that reaches it."""
    h, w = image.shape
    a00, a01, a02 = affine[0, 0], affine[0, 1], affine[0, 2]
    a10, a11, a12 = affine[1, 0], affine[1, 1], affine[1, 2]
    reach_x, reach_y = (abs(a00) + abs(a01)) * radius, (abs(a10) + abs(a11)) * radius
    inside = a02 - reach_x >= 0.0 and a02 + reach_x < w - 1.0
    inside = inside and a12 - reach_y >= 0.0 and a12 + reach_y < h - 1.0
    p = 0
    for vy in range(-radius, radius + 1):
        x = a01 * vy + a02 - a00 * radius
        y = a11 * vy + a12 - a10 * radius
        for _ in range(2 * radius + 1):
            out[p] = _interior(image, x, y) if inside else _bilinear(image, x, y)
            p += 1
            x += a00
            y += a10


@njit(cache=True, fastmath=True, inline="always")
def _interior(image, x, y):
    """The grey level of `image` at (x, y), its four neighbours inside the image."""
    x0, y0 = int(x), int(y)
    fx, fy = x - x0, y - y0
    i00, i01 = np.float64(image[y0, x0]), np.float64(image[y0, x0 + 1])
    i10, i11 = np.float64(image[y0 + 1, x0]), np.float64(image[y0 + 1, x0 + 1])
    top = i00 + (i01 - i00) * fx
    bottom = i10 + (i11 - i10) * fx
    return top + (bottom - top) * fy


@njit(cache=True, fastmath=True, nogil=True)
def _mean_deviation(values):
    """The mean of (P,) values and their standard deviation (np.std's) + 1e-6."""
    mean = values.mean()
    total = 0.0
    for v in values:
        total += (v - mean) * (v - mean)
    return mean, np.sqrt(total / values.size) + 1e-6


@njit(cache=True, fastmath=True, nogil=True)
def sample(image, affine, radius):
    """(n, P) float32 grey levels at A u + c for each warp of (n, 2, 3), u the square patch grid
    of `radius` (_sample_one)."""
    side = 2 * radius + 1
    out = np.empty((affine.shape[0], side * side), np.float32)
    row = np.empty(side * side)
    for i in range(affine.shape[0]):
        _sample_one(image, affine[i], radius, row)
        out[i] = row
    return out


@njit(cache=True, fastmath=True, nogil=True)
def residual(image, affine, standard, radius):
    """(n,) RMS difference between each warped patch at zero mean and unit deviation and its
    template's standardized values (n, P), on the patch grid of `radius`."""
    out = np.empty(affine.shape[0])
    row = np.empty(standard.shape[1])
    for i in range(affine.shape[0]):
        out[i] = _residual_one(image, affine[i], standard[i], radius, row)
    return out


@njit(cache=True, fastmath=True, nogil=True)
def _residual_one(image, affine, standard, radius, row):
    """residual() of one warp (2, 3) and template (P,); row (P,) is scratch space."""
    _sample_one(image, affine, radius, row)
    mean, deviation = _mean_deviation(row)
    total = 0.0
    for p in range(row.size):
        d = (row[p] - mean) / deviation - standard[p]
        total += d * d
    return np.sqrt(total / row.size)


@njit(cache=True, fastmath=True, nogil=True)
def _compose_inverse(affine, dp):
    """W(p) <- W(p) o W(dp)^-1 for one 2x3 warp, with W(dp) x = D x + s, D = I + [[dp0, dp1],
    [dp2, dp3]], s = (dp4, dp5): A <- A D^-1, t <- t - A D^-1 s."""
    a, b, c, d = 1.0 + dp[0], dp[1], dp[2], 1.0 + dp[3]
    det = a * d - b * c
    i00, i01, i10, i11 = d / det, -b / det, -c / det, a / det
    for r in range(2):
        m0 = affine[r, 0] * i00 + affine[r, 1] * i10
        m1 = affine[r, 0] * i01 + affine[r, 1] * i11
        affine[r, 0], affine[r, 1] = m0, m1
        affine[r, 2] -= m0 * dp[4] + m1 * dp[5]


@njit(cache=True, fastmath=True, nogil=True)
def refine(image, affine, templates, radius, iterations, tolerance, similarity):
    """Align each template in `image` from its warp: (the aligned warps, updated in place in
    affine (n, 2, 3) float64, and their residuals (n,)).

    templates: (values (n, P), gain (n, k, P), standard (n, P), mean (n,), deviation (n,)), as
    tracking.Templates holds them. Per point and iteration: sample the warped patch (the grid of
    `radius`), match its mean and deviation to the template's, dp = gain x (patch - values), and
    compose W(dp)^-1; a point stops when its translation step is under `tolerance` pixels.
    similarity: k = 4 parameters (scale, rotation, translation) instead of the affine's 6.

    The residual (as residual() defines it) is the error's RMS over the template's deviation:
    the error is that deviation times the difference of the standardized patch and template. It
    is taken from the last iteration's patch, before its final step of under `tolerance` pixels
    (approximation, docs/deviations.md), or sampled again where `iterations` ran out first.
    """
    values, gain, standard, mean, deviation = templates
    count, k = values.shape[1], gain.shape[1]
    row = np.empty(count)
    step = np.empty(k)
    dp = np.empty(6)
    residuals = np.empty(affine.shape[0])
    for i in range(affine.shape[0]):
        converged = False
        for _ in range(iterations):
            _sample_one(image, affine[i], radius, row)
            w_mean, w_deviation = _mean_deviation(row)
            scale = deviation[i] / w_deviation
            squares = 0.0
            for j in range(count):
                row[j] = (row[j] - w_mean) * scale + mean[i] - values[i, j]
                squares += row[j] * row[j]
            residuals[i] = np.sqrt(squares / count) / deviation[i]
            for q in range(k):
                total = 0.0
                for j in range(count):
                    total += gain[i, q, j] * row[j]
                step[q] = total
            if similarity:
                dp[0], dp[1], dp[2], dp[3] = step[0], -step[1], step[1], step[0]
                dp[4], dp[5] = step[2], step[3]
            else:
                dp[:] = step
            _compose_inverse(affine[i], dp)
            if np.sqrt(dp[4] * dp[4] + dp[5] * dp[5]) <= tolerance:
                converged = True
                break
        if not converged:
            residuals[i] = _residual_one(image, affine[i], standard[i], radius, row)
    return affine, residuals


@njit(cache=True, fastmath=True, nogil=True)
def inside(affine, radius, width, height):
    """(n,) whether each warped square patch of `radius` lies in a width x height image: its
    corners do (an affine map keeps the patch a parallelogram)."""
    out = np.empty(affine.shape[0], np.bool_)
    for i in range(affine.shape[0]):
        ok = True
        for sx in (-radius, radius):
            for sy in (-radius, radius):
                x = affine[i, 0, 0] * sx + affine[i, 0, 1] * sy + affine[i, 0, 2]
                y = affine[i, 1, 0] * sx + affine[i, 1, 1] * sy + affine[i, 1, 2]
                ok = ok and 0.0 <= x <= width - 1.0 and 0.0 <= y <= height - 1.0
        out[i] = ok
    return out


@njit(cache=True, fastmath=True, nogil=True)
def plausible(before, after, max_change, max_anisotropy):
    """(n,) whether each patch's affine shape (2, 2) changed little from `before` to `after`,
    ||before^-1 after - I||_F < max_change, and stays well-conditioned, its singular values
    s1 < max_anisotropy s2 (in closed form: s1^2 + s2^2 = ||M||_F^2, s1 s2 = |det M|)."""
    out = np.empty(before.shape[0], np.bool_)
    for i in range(before.shape[0]):
        a, b, c, d = before[i, 0, 0], before[i, 0, 1], before[i, 1, 0], before[i, 1, 1]
        det = a * d - b * c
        e, f, g, h = after[i, 0, 0], after[i, 0, 1], after[i, 1, 0], after[i, 1, 1]
        m00 = (d * e - b * g) / det - 1.0
        m01 = (d * f - b * h) / det
        m10 = (a * g - c * e) / det
        m11 = (a * h - c * f) / det - 1.0
        change = np.sqrt(m00 * m00 + m01 * m01 + m10 * m10 + m11 * m11)
        frobenius2, area = e * e + f * f + g * g + h * h, abs(e * h - f * g)
        root_sum = np.sqrt(frobenius2 + 2.0 * area)
        root_difference = np.sqrt(max(frobenius2 - 2.0 * area, 0.0))
        largest, smallest = root_sum + root_difference, root_sum - root_difference
        out[i] = change < max_change and largest < max_anisotropy * smallest
    return out
