"""Point tracking (step 1 of the control loop, Fig. 3): pyramidal KLT plus affine-photometric
refinement.

One module for the tracker's three parts (LK prediction, the refinement, the point table):
they share the patch layout. The refinement's per-pixel loops are compiled (alignment.py).

Each frame, every tracked point is first followed from the previous frame by pyramidal
Lucas-Kanade with a forward-backward check (OpenCV's lk_track): it must come back within
`fb_threshold` pixels of where it started. The prediction is then refined against the point's
own template, the patch around it in the image where tracking started, under an affine warp
and an affine change of illumination, as in the tracker the paper cites for this step
[Jin, Favaro and Soatto, 2001]; a point whose refined patch no longer matches its template
(normalized residual over `max_residual`) is an outlier, occluded or lost, and is dropped. So
positions do not drift with the frame-to-frame errors, and points leaving the image or hidden
behind another surface are dropped rather than kept at a wrong position.

The refinement is the inverse-compositional image alignment of Baker and Matthews (2004), a
compiled loop over the points (alignment.py); illumination is compensated by matching the mean
and standard deviation of the warped patch to the template's at each iteration.
"""

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, fields
from functools import partial

import cv2
import numpy as np

from qvs_nav.core.perception import alignment, workers

LK_PARAMS = dict(
    winSize=(11, 11),
    maxLevel=3,
    criteria=(cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.01),
)


def track_klt(
    previous: np.ndarray,
    current: np.ndarray,
    points: np.ndarray,
    fb_threshold: float = 1.0,
    border: float = 4.0,
    guess: np.ndarray = None,
    **lk_params,
) -> tuple:
    """Pyramidal LK of (n, 2) pixel points with a forward-backward check: (positions, kept mask).

    guess: where each point is expected in `current` (LK starts there instead of at `points`).
    """
    forward, kept = start_klt(previous, current, points, fb_threshold, border, guess, **lk_params)
    return forward, kept()


def start_klt(
    previous: np.ndarray,
    current: np.ndarray,
    points: np.ndarray,
    fb_threshold: float = 1.0,
    border: float = 4.0,
    guess: np.ndarray = None,
    worker: ThreadPoolExecutor = None,
    **lk_params,
) -> tuple:
    """track_klt's forward pass now and its forward-backward check on `worker` meanwhile (here
    when None): (positions (n, 2), kept: a callable returning the kept mask, waiting for the
    check). The check's LK releases the GIL, so the caller's work on the positions runs beside
    it."""
    lk = {**LK_PARAMS, **lk_params}
    p0 = np.array(points, np.float32).reshape(
        -1, 1, 2
    )  # a copy: the caller may replace its points
    if len(p0) == 0:
        return np.zeros((0, 2), np.float32), lambda: np.zeros(0, bool)
    start = None if guess is None else np.asarray(guess, np.float32).reshape(-1, 1, 2)
    forward, status = _lk(previous, current, p0, start, lk)
    check = partial(
        _forward_backward,
        previous,
        current,
        p0,
        forward,
        status,
        guess is not None,
        fb_threshold,
        border,
        lk,
    )
    if worker is None:
        kept = check()
        return forward, lambda: kept
    return forward, worker.submit(check).result


def _lk(previous: np.ndarray, current: np.ndarray, p0: np.ndarray, start, lk: dict) -> tuple:
    """OpenCV's pyramidal LK of (n, 1, 2) points, from `start` (n, 1, 2) when given, from the
    points otherwise: (positions (n, 2), tracked (n,) bool)."""
    if start is None:
        moved, status, _ = cv2.calcOpticalFlowPyrLK(previous, current, p0, None, **lk)
    else:
        moved, status, _ = cv2.calcOpticalFlowPyrLK(
            previous, current, p0, start.copy(), flags=cv2.OPTFLOW_USE_INITIAL_FLOW, **lk
        )
    return moved.reshape(-1, 2), status.ravel() == 1


def _forward_backward(
    previous,
    current,
    p0,
    forward,
    status,
    from_start: bool,
    fb_threshold: float,
    border: float,
    lk: dict,
) -> np.ndarray:
    """The kept mask: tracked both ways, back within fb_threshold px of the start, inside the
    border. from_start: the backward pass starts at the points (as the forward one started at
    their guesses), else at the forward positions."""
    backward, status_b = _lk(
        current, previous, forward.reshape(-1, 1, 2), p0 if from_start else None, lk
    )
    h, w = current.shape[:2]
    return (
        status
        & status_b
        & (np.linalg.norm(backward - p0.reshape(-1, 2), axis=1) < fb_threshold)
        & (forward[:, 0] >= border)
        & (forward[:, 0] <= w - 1 - border)
        & (forward[:, 1] >= border)
        & (forward[:, 1] <= h - 1 - border)
    )


@dataclass
class Templates:
    """Per-point template patches and the constant parts of the inverse-compositional update."""

    values: np.ndarray  # (n, P) template grey levels on the patch grid
    gain: np.ndarray  # (n, k, P) H^-1 SD^T: maps the patch error to the k warp parameters' step
    usable: np.ndarray  # (n,) enough texture for a well-posed alignment
    standard: np.ndarray  # (n, P) the values at zero mean and unit deviation (residual)
    mean: np.ndarray  # (n,) the values' mean and
    deviation: (
        np.ndarray
    )  # (n,) standard deviation + 1e-6, to which the warped patch's are matched


class AffineRefiner:
    """Inverse-compositional alignment with gain and bias compensation, for every point.

    model 'affine' (6 parameters) or 'similarity' (4: scale, rotation, translation), which
    cannot squeeze a partly occluded patch onto its visible part. A point stops iterating when
    its translation step is under `step_tolerance` pixels: 0.03 gives points as close to their
    exact projections as 0.01 (median 0.028-0.032 px over the motions of test_tracking.py) in
    55 % of the refinement time.
    """

    def __init__(
        self,
        radius: int = 7,
        iterations: int = 12,
        step_tolerance: float = 0.03,
        model: str = "affine",
    ):
        if model not in ("affine", "similarity"):
            raise ValueError(f"unknown warp model {model!r}: use 'affine' or 'similarity'")
        self.model = model
        self.radius = radius
        self.iterations = iterations
        self.step_tolerance = step_tolerance
        r = np.arange(-radius, radius + 1, dtype=np.float32)
        uy, ux = np.meshgrid(r, r, indexing="ij")
        self.u = np.stack([ux.ravel(), uy.ravel()], axis=1)  # (P, 2) patch grid, template frame

    def empty(self) -> Templates:
        """No templates, to start a tracker with."""
        p, k = len(self.u), 6 if self.model == "affine" else 4
        return _template_set(
            np.zeros((0, p), np.float32), np.zeros((0, k, p), np.float32), np.zeros(0, bool)
        )

    @staticmethod
    def _sample(image: np.ndarray, affine: np.ndarray, radius: int) -> np.ndarray:
        """Grey levels (n, P) at A u + c for each point's warp (n, 2, 3), u the square patch
        grid of `radius`, as self.u for self.radius (alignment.sample: bilinear, the border
        replicated)."""
        return alignment.sample(_grey(image), np.ascontiguousarray(affine, np.float64), radius)

    def inside(self, image: np.ndarray, affine: np.ndarray) -> np.ndarray:
        """Whether each warped patch (n, 2, 3) lies in the image (alignment.inside)."""
        h, w = image.shape[:2]
        return alignment.inside(np.ascontiguousarray(affine, np.float64), self.radius, w, h)

    def templates(self, image: np.ndarray, points: np.ndarray) -> Templates:
        """Template patches around (n, 2) points of `image`, and their steepest-descent images."""
        n = len(points)
        side = 2 * self.radius + 3  # one pixel more around, for the gradients
        patch = self._sample(image, _identity_warps(points), self.radius + 1)
        patch = patch.reshape(n, side, side)
        tx = 0.5 * (patch[:, 1:-1, 2:] - patch[:, 1:-1, :-2]).reshape(n, -1)
        ty = 0.5 * (patch[:, 2:, 1:-1] - patch[:, :-2, 1:-1]).reshape(n, -1)
        ux, uy = self.u[:, 0], self.u[:, 1]
        if self.model == "affine":
            steepest = np.stack([tx * ux, tx * uy, ty * ux, ty * uy, tx, ty], axis=2)
        else:
            steepest = np.stack([tx * ux + ty * uy, ty * ux - tx * uy, tx, ty], axis=2)
        steepest_t = steepest.transpose(0, 2, 1).astype(np.float64)
        hessian = steepest_t @ steepest_t.transpose(0, 2, 1)
        usable = np.linalg.cond(hessian) < 1e7
        hessian[~usable] = np.eye(hessian.shape[1])
        gain = (np.linalg.inv(hessian) @ steepest_t).astype(np.float32)
        values = patch[:, 1:-1, 1:-1].reshape(n, -1)
        return _template_set(values, gain, usable)

    def refine(self, image: np.ndarray, templates: Templates, affine: np.ndarray) -> tuple:
        """Align each template in `image` from the warps (n, 2, 3): (the aligned warps (n, 2, 3),
        their residuals (n,) as residual() gives them; alignment.refine)."""
        return alignment.refine(
            _grey(image),
            np.array(affine, np.float64),
            (
                templates.values,
                templates.gain,
                templates.standard,
                templates.mean,
                templates.deviation,
            ),
            self.radius,
            self.iterations,
            self.step_tolerance,
            self.model == "similarity",
        )

    def residual(self, image: np.ndarray, templates: Templates, *affines: np.ndarray) -> list:
        """RMS difference of the zero-mean, unit-variance patch and template under each set of
        warps (n, 2, 3) given: one (n,) array per set (alignment.residual)."""
        grey = _grey(image)
        return [
            alignment.residual(
                grey, np.ascontiguousarray(a, np.float64), templates.standard, self.radius
            )
            for a in affines
        ]


def _grey(image: np.ndarray) -> np.ndarray:
    """The image as the compiled loops take it: C-contiguous, two-dimensional."""
    return np.ascontiguousarray(image)


def _identity_warps(points: np.ndarray) -> np.ndarray:
    """(n, 2, 3) affine warps [I | p] placing each patch at its point."""
    affine = np.zeros((len(points), 2, 3))
    affine[:, 0, 0] = affine[:, 1, 1] = 1.0
    affine[:, :, 2] = points
    return affine


class PointTracker:
    """Tracks identified points from frame to frame; each keeps the template of the image it
    entered in.

    `add(points)` registers points of the latest image; `track(image)` follows every live point
    into the next image and returns (ids, positions) of those still tracked. A point that fails
    the forward-backward check, leaves the image by `border` pixels or no longer matches its
    template (`max_residual`) or whose patch deforms implausibly (`max_deformation` per frame,
    `max_anisotropy` in all) is dropped for good. With a `camera`, points come and go in ideal
    pixels and are tracked at their raw ones in the images (its lens distortion).
    """

    def __init__(
        self,
        camera=None,
        fb_threshold: float = 1.0,
        max_residual: float = 0.3,
        border: float = 4.0,
        max_correction: float = 2.0,
        max_deformation: float = 0.25,
        max_anisotropy: float = 1.5,
        refine: bool = True,
        model: str = "affine",
        **lk_params,
    ):
        self.fb_threshold = fb_threshold
        self.max_residual = max_residual
        self.max_deformation = max_deformation
        self.max_anisotropy = max_anisotropy
        self.border = border
        self.max_correction = max_correction
        self.refine = refine
        self.lk_params = lk_params
        self.refiner = AffineRefiner(model=model)
        self.camera = camera if camera is not None and camera.distorted else None
        self._next_id = 0
        self.reset(None)

    def reset(self, image: np.ndarray) -> None:
        """Forget every point; `image` becomes the latest frame."""
        self._image = image
        self.ids = np.zeros(0, int)
        self.points = np.zeros((0, 2), np.float32)
        self._affine = np.zeros((0, 2, 3))
        self._templates = self.refiner.empty()

    def add(self, points: np.ndarray, ids=None) -> np.ndarray:
        """Start tracking (n, 2) pixel points of the latest frame; returns their ids."""
        points = np.asarray(points, float).reshape(-1, 2)
        if self.camera is not None:
            points = self.camera.distort_pixels(points)
        points = points.astype(np.float32)
        if ids is None:
            ids = np.arange(self._next_id, self._next_id + len(points))
        ids = np.asarray(ids, int)
        self._next_id = max(self._next_id, int(ids.max(initial=-1)) + 1)
        affine = _identity_warps(points)
        templates = self.refiner.templates(self._image, points)
        keep = templates.usable
        self.ids = np.concatenate([self.ids, ids[keep]])
        self.points = np.concatenate([self.points, points[keep]])
        self._affine = np.concatenate([self._affine, affine[keep]])
        self._templates = _concat_templates(self._templates, _select_templates(templates, keep))
        return ids[keep]

    def track(self, image: np.ndarray) -> tuple:
        """Follow the live points into `image`: (ids, positions (n, 2)) of the points still
        tracked."""
        # the backward pass of the check runs on the worker thread (workers.py) beside the
        # refinement
        predicted, check = start_klt(
            self._image,
            image,
            self.points,
            self.fb_threshold,
            self.border,
            worker=workers.worker(),
            **self.lk_params,
        )
        self._image = image
        affine = self._affine.copy()
        affine[:, :, 2] = predicted
        if self.refine and len(affine):
            affine, residual = self.refiner.refine(image, self._templates, affine)
            # a partly occluded patch can be fitted by squeezing the warp onto its visible part;
            # with the last frame's shape at the new position it no longer matches its template
            rigid = self._affine.copy()
            rigid[:, :, 2] = affine[:, :, 2]
            (rigid_residual,) = self.refiner.residual(image, self._templates, rigid)
            correction = np.linalg.norm(affine[:, :, 2] - predicted, axis=1)
            kept = (
                self.refiner.inside(image, affine)
                & (residual < self.max_residual)
                & (rigid_residual < self.max_residual)
                & (correction < self.max_correction)
                & self._plausible_deformation(self._affine[:, :, :2], affine[:, :, :2])
                & check()
            )
        else:
            kept = check()
        self._keep(kept, affine)
        if self.camera is not None:
            return self.ids.copy(), self.camera.undistort_pixels(self.points).astype(np.float32)
        return self.ids.copy(), self.points.copy()

    def drop(self, ids) -> None:
        """Stop tracking the points with these ids."""
        self._keep(~np.isin(self.ids, np.asarray(ids, int)), self._affine)

    def _plausible_deformation(self, before: np.ndarray, after: np.ndarray) -> np.ndarray:
        """The patch's affine shape changed little since the last frame and stays
        well-conditioned (alignment.plausible)."""
        return alignment.plausible(
            np.ascontiguousarray(before, np.float64),
            np.ascontiguousarray(after, np.float64),
            self.max_deformation,
            self.max_anisotropy,
        )

    def _keep(self, kept: np.ndarray, affine: np.ndarray) -> None:
        if kept.all():  # no copy of the templates
            self.points, self._affine = affine[:, :, 2].astype(np.float32), affine
            return
        self.ids = self.ids[kept]
        self.points = affine[kept, :, 2].astype(np.float32)
        self._affine = affine[kept]
        self._templates = _select_templates(self._templates, kept)


def _template_set(values: np.ndarray, gain: np.ndarray, usable: np.ndarray) -> Templates:
    """Templates of these values, with what refine() and residual() compute from them once (the
    values at zero mean and unit deviation, np.std's + 1e-6)."""
    mean, deviation = values.mean(axis=1), values.std(axis=1) + 1e-6
    standard = (values - mean[:, None]) / deviation[:, None]
    return Templates(values, gain, usable, standard, mean, deviation)


def _select_templates(t: Templates, keep: np.ndarray) -> Templates:
    return Templates(*(getattr(t, f.name)[keep] for f in fields(Templates)))


def _concat_templates(a: Templates, b: Templates) -> Templates:
    return Templates(
        *(np.concatenate([getattr(a, f.name), getattr(b, f.name)]) for f in fields(Templates))
    )
