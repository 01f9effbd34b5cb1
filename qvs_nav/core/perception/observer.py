"""The navigation's perception (steps 1-3 of Fig. 3): camera frames to Observations. One
module for TrackedObserver, whose per-frame steps share its state (what is tracked, each
set's transfer, the points on probation).

In each frame the path's points in view are tracked (KLT with template refinement), and the points
of each M_i that are not tracked are transferred into the current view from the tracked ones (eqs.
1-4, or eq. 21 when M_i is planar). Transferred points that enter the image are registered against
the path image warped into the view, then tracked; one whose registration fails is tried again
register_retry frames later, not in every frame (most that fail fail again the next frame). A
tracked point that its set's transfer places more than reject_px away is a tracking error: it is
dropped and takes its transferred position, unless over a quarter of the set's tracked points are
and the transfer was fitted to them: then the transfer is doubted, not the points. Every
search_every frames the sets ahead that transfer cannot place yet are searched for by their
descriptors (recognition.py). A recognized point that its set's transfer places over look_alike_px
away is the same texture elsewhere and is not tracked. Recognized points that their set's transfer
model could not check are tracked on probation: they take part in fitting the set's transfer, but
the Observation shows them only once that transfer places them within reject_px (or drops them when
it contradicts them).
"""

import numpy as np

from qvs_nav.core.errors import DegenerateInputError, QvsNavError
from qvs_nav.core.geometry.camera import Camera
from qvs_nav.core.geometry.homography import estimate_homography
from qvs_nav.core.geometry.points import placed
from qvs_nav.core.path import ImagePath
from qvs_nav.core.perception.observation import Observation
from qvs_nav.core.perception.recognition import SetRecognizer
from qvs_nav.core.perception.registration import register
from qvs_nav.core.perception.tracking import PointTracker
from qvs_nav.core.perception.transfer import (
    chain_homographies,
    epipole_in_view,
    plane_in_view,
    resect_view,
    resection_spread,
    transfer,
)
from qvs_nav.core.perception.workers import worker


class TrackedObserver:
    """Turns camera frames into Observations: tracked positions, and transferred ones elsewhere.

    A set whose matches are all planar is transferred with the homography tH_i of its first
    image psi_i: fitted to its tracked points when enough are tracked, otherwise chained from
    the neighbouring image's, tH_i = tH_{i-1} (i-1)H_i (eq. 21). A non-planar set is transferred
    by plane + parallax from its own tracked points (eqs. 1-4), at least min_fit of them.
    """

    def __init__(
        self,
        path: ImagePath,
        models: list,
        camera: Camera,
        images: list,
        threshold_px: float = 2.0,
        entry_margin_px: float = 8.0,
        min_fit: int = 10,
        reject_px: float = 6.0,
        doubt_share: float = 0.25,
        search_every: int = 5,
        search_ahead: int = 2,
        located_share: float = 0.5,
        register_retry: int = 5,
        look_alike_px: float = 40.0,
    ):
        self.path, self.models, self.camera, self.images = path, models, camera, images
        first_image = images[0]
        self.threshold = threshold_px / camera.fx
        self.entry_margin = entry_margin_px
        self.min_fit = min_fit
        self.reject, self.doubt_share = reject_px / camera.fx, doubt_share
        self.search_every, self.search_ahead, self.located_share = (
            search_every,
            search_ahead,
            located_share,
        )
        self.register_retry = register_retry
        self.look_alike = look_alike_px / camera.fx
        # id -> (set, row) of the first set each point is in: where its transfer is read
        self._row_of = {}
        for index, S in enumerate(path.sets):
            for row, point in enumerate(S.ids.tolist()):
                self._row_of.setdefault(point, (index, row))
        # id -> the frame from which a point whose registration failed is tried again
        self._retry_at = {}
        self.recognizer = SetRecognizer(
            path, models, camera, images, threshold_px, min_fit, reject_px
        )
        self.frames = 0
        self._pending = None  # the deferred part of the last observe() (prepare_next)
        self._preparing = None  # that part running on the worker thread (prepare_in_background)
        self._unchecked = set()  # ids of the tracked points on probation (recognized, unchecked)
        self._id_bound = 1 + max(
            int(S.ids.max(initial=-1)) for S in path.sets
        )  # _by_set's table size
        # i-1 H_i: psi_i -> psi_{i-1}, from M_{i-1} (in_next -> in_first)
        self.backward = [None] + [self._fit(S.in_next, S.in_first) for S in path.sets]
        self.tracker = PointTracker(camera)
        self.tracker.reset(first_image)
        first = path.sets[0]
        self.tracker.add(camera.to_pixels(first.in_first), first.ids)  # the start view is psi_0

    def _fit(self, a, b):
        try:
            return estimate_homography(a, b, self.threshold)[0]
        except QvsNavError:
            return None

    def _image_homographies(self, known, positions) -> tuple:
        """tH_i of the planar sets' first images (None elsewhere), eq. 21 across planar neighbours,
        and whether each set's transfer is fitted to its own tracked points (a non-planar set's
        always is, eqs. 1-4; a planar set's unless its tH_i is chained or missing).

        Chaining is only valid through homographies of the scene's one plane, so a gap is bridged
        from psi_{i-1} only when M_{i-1} and M_i are both planar.
        """
        planar = [m.planar for m in self.models]
        H = []
        for i, S in enumerate(self.path.sets):
            k = known[i]
            H.append(
                self._fit(S.in_first[k], positions[i][k])
                if planar[i] and k.sum() >= self.min_fit
                else None
            )
        own = [not p or h is not None for p, h in zip(planar, H)]
        for i in range(1, len(H)):
            if (
                H[i] is None
                and planar[i]
                and planar[i - 1]
                and H[i - 1] is not None
                and self.backward[i] is not None
            ):
                H[i] = chain_homographies(H[i - 1], self.backward[i])
        return H, own

    def _parallax_geometry(self, model, m1_set, m1, m3, idx) -> tuple:
        """3H'1, k c3 and the transferable points of a non-planar set from its tracked points.

        The paper's way (view_geometry): 3H1 from the tracked points on the reference plane, then
        c3 from the parallax of those off it. A set whose tracked points show no parallax (all on
        the plane, or the view too close to psi_index) gives no epipole: only its points on the
        plane transfer, by 3H1 alone (beta'_j = 0), and c3 is None: the recognizer is to find
        the others (_recognize). With fewer than MIN_PLANE_POINTS tracked on the plane, eq. 4 is
        fitted to all of them at once (resect_view), and only the points the resection
        determines are transferred: those that move by at most reject_px between its fits to
        subsets of its inliers (resection_spread; docs/deviations.md).

        The plane and epipole are fitted to a few of the tracked points (those on the plane,
        those off it that the epipole supports), and a transfer they give that over doubt_share
        of the set's tracked points contradict (_contradicts) is not used: eq. 4 is fitted to
        all of them instead (the resection), and the set is not transferred when that is
        contradicted too (docs/deviations.md). Raises QvsNavError when nothing fits."""
        try:
            H31 = plane_in_view(model, m1, m3, idx, self.threshold)
        except QvsNavError:
            return self._resection(model, m1_set, m1, m3, idx)
        try:
            c3 = epipole_in_view(model, H31, m1, m3, idx, self.threshold)
        except QvsNavError:
            return H31, None, model.on_plane & ~model.outliers
        if self._contradicts(model, H31, c3, m1, m3, idx):
            return self._resection(model, m1_set, m1, m3, idx)
        return H31, c3, np.ones(len(model.beta), bool)

    def _resection(self, model, m1_set, m1, m3, idx) -> tuple:
        """3H'1, k c3 of eq. 4 fitted to all the tracked points (resect_view) and the points it
        determines (resection_spread); raises QvsNavError when it cannot be fitted or the tracked
        points among those it determines contradict it (_contradicts)."""
        H31, c3 = resect_view(model, m1, m3, idx, self.threshold)
        transferable = (
            resection_spread(model, m1, m3, idx, H31, c3, m1_set, self.threshold) <= self.reject
        )
        if self._contradicts(model, H31, c3, m1, m3, idx, transferable[idx]):
            raise DegenerateInputError(
                "transfer to a new view: the set's tracked points contradict the resection"
            )
        return H31, c3, transferable

    def _contradicts(self, model, H31, c3, m1, m3, idx, placed=True) -> bool:
        """Whether over doubt_share of the tracked points that (H31, c3) places (`placed`, and
        not the model's outliers) are transferred over reject_px from where they are tracked, or
        to infinity: the rule by which observe() doubts a transfer rather than its points
        (_contradicted)."""
        usable = ~model.outliers[idx] & placed
        distance = np.linalg.norm(
            transfer(H31, c3, m1[usable], model.beta[idx][usable]) - m3[usable], axis=1
        )
        return bool(
            _too_many(np.count_nonzero(~(distance <= self.reject)), usable.sum(), self.doubt_share)
        )

    def _predict(self, index: int, known: np.ndarray, positions: np.ndarray, H_image) -> tuple:
        """Positions of M_index's points in the current view (eq. 21 or eqs. 1-4), tH_index, and
        whether a non-planar set was placed by its reference plane alone (no epipole)."""
        S, model = self.path.sets[index], self.models[index]
        idx = np.flatnonzero(known)
        unknown = lambda: (np.full((len(S), 2), np.nan), None, False)
        if model.planar:
            if H_image is None:
                return unknown()
            H31, c3, transferable = H_image, None, None
        else:
            if len(idx) < self.min_fit:
                return unknown()
            try:
                H31, c3, transferable = self._parallax_geometry(
                    model, S.in_first, S.in_first[idx], positions[idx], idx
                )
            except QvsNavError:
                return unknown()
        predicted, depth_sign = transfer(H31, c3, S.in_first, model.beta, with_sign=True)
        if transferable is not None:
            predicted[~transferable] = np.nan
        # a point on the other side of the camera than the tracked ones is behind it: not in view
        reference = _median_sign(depth_sign[idx]) if len(idx) else 1.0
        predicted[depth_sign * reference <= 0] = np.nan
        return predicted, H31, not model.planar and c3 is None

    def _contradicted(
        self, known: np.ndarray, distance: np.ndarray, doubt: bool = True
    ) -> np.ndarray:
        """The tracked points that the set's transfer places over reject_px away (`distance`
        between transferred and tracked positions, NaN where one is unknown), which are dropped
        as tracking errors; none when they are over doubt_share of the set's tracked points and
        the transfer may be `doubt`ed.

        Points do not drift together; a transfer does: when many tracked points disagree with
        their set's transfer, the transfer is the one in doubt. A planar set's transfer chained
        from a neighbour's homography (`doubt` False: too few of its points tracked to fit its
        own) is not doubted, although it may be the wrong one: its tracked points kept among
        chained ones would make a set no homography fits.
        """
        wrong = known & (distance > self.reject)  # NaN: False
        return (
            np.zeros_like(wrong)
            if doubt and _too_many(wrong.sum(), known.sum(), self.doubt_share)
            else wrong
        )

    def _register(
        self, index: int, H31: np.ndarray, image: np.ndarray, new: list, predicted: np.ndarray
    ) -> tuple:
        """Entering points located in the current image (registration.register: psi_index warped
        into the current view by the homography of its reference plane, then KLT), so a transfer
        error of a few pixels is corrected before the point is tracked. A point off the plane is
        searched from its transferred position (the parallax beta'_j c3 of eq. 4 apart).
        Returns (positions, found mask)."""
        return register(
            self.images[index],
            image,
            H31,
            self.camera,
            self.path.sets[index].in_first[new],
            predicted,
        )

    def _recognize(
        self, image: np.ndarray, positions: list, known: list, visible: list, plane_only: set
    ) -> tuple:
        """Points recognized in the image (recognition.py) of the sets that need them: the
        search_ahead sets after the furthest one located (at least located_share of its points
        with a position), the sets in view of whose points in the image fewer than
        located_share are tracked (the others only transferred), and the non-planar sets in
        view whose transfer had no epipole (`plane_only`): their points off the plane have no
        position, and transfer cannot give them one until some of them are tracked."""
        located = [placed(p).mean() >= self.located_share for p in positions]
        furthest = max((i for i, ok in enumerate(located) if ok), default=-1)
        wanted = set(range(furthest + 1, min(furthest + 1 + self.search_ahead, self.path.N)))
        wanted.update(
            i
            for i, (k, v) in enumerate(zip(known, visible))
            if v.sum() >= self.min_fit
            and ((k & v).sum() < self.located_share * v.sum() or i in plane_only)
        )
        return self.recognizer.find(image, sorted(wanted)) if wanted else ({}, set())

    def observe(self, image: np.ndarray, defer: bool = False) -> Observation:
        """The Observation of a camera frame: every set's points tracked or transferred, and in
        view.

        What only prepares the next frame (dropping the contradicted points, registering the
        entering ones, recognizing sets) changes nothing in this frame's Observation; with
        `defer` it is left for prepare_next(), which the next observe() runs first if the caller
        has not, so a node can publish the Observation before doing it. Either way the
        Observations are the same."""
        self.prepare_next()
        ids, pixels = self.tracker.track(image)
        tracked = set(ids.tolist())
        self._unchecked.intersection_update(tracked)
        known, positions = self._by_set(ids, self.camera.to_normalized(pixels))
        H_images, own_fit = self._image_homographies(known, positions)
        visible, entries, inconsistent, plane_only = [], [], set(), set()
        for index, S in enumerate(self.path.sets):
            k, current = known[index], positions[index]
            probation = (
                k & np.isin(S.ids, list(self._unchecked))
                if self._unchecked
                else np.zeros(len(S), bool)
            )
            H31, held = None, np.zeros(len(S), bool)
            if not k.all() or probation.any():
                predicted, H31, by_plane = self._predict(index, k, current, H_images[index])
                if by_plane:
                    plane_only.add(index)
                distance = np.linalg.norm(
                    predicted - current, axis=1
                )  # NaN where either is unknown
                wrong = self._contradicted(k, distance, doubt=own_fit[index])
                inconsistent.update(S.ids[wrong].tolist())
                if probation.any():
                    confirmed = probation & (distance <= self.reject)  # NaN: False
                    self._unchecked.difference_update(S.ids[confirmed].tolist())
                    held = (
                        probation & ~confirmed & ~wrong
                    )  # tracked, not shown until the transfer agrees
                    k &= ~held
                k &= ~wrong
                current[~k] = predicted[~k]
            # NaN positions compare False: neither in the image nor entering
            in_pixels = self.camera.to_pixels(current)
            inside = self.camera.in_image(in_pixels)
            new = np.flatnonzero(self.camera.in_image(in_pixels, self.entry_margin) & ~k & ~held)
            if len(new) and H31 is not None:
                entries.append((index, H31, new, current[new]))
            visible.append(inside)
        self.frames += 1
        observation = Observation(positions, visible, known)
        self._pending = (image, tracked, observation, entries, inconsistent, plane_only)
        if not defer:
            self.prepare_next()
        return observation

    def _by_set(self, ids: np.ndarray, normalized: np.ndarray) -> tuple:
        """Each set's tracked mask and positions ((n, 2), NaN where not tracked) from the
        tracker's ids and their (normalized) positions, through a table from id to row."""
        row = np.full(max(self._id_bound, int(ids.max(initial=-1)) + 1), -1)
        row[ids] = np.arange(len(ids))
        known, positions = [], []
        for S in self.path.sets:
            rows = row[S.ids]
            k = rows >= 0
            current = np.full((len(S), 2), np.nan)
            current[k] = normalized[rows[k]]
            known.append(k)
            positions.append(current)
        return known, positions

    def prepare_next(self) -> None:
        """The deferred part of the last observe(): its contradicted points dropped, its entering
        points registered (in the order of their sets; a point of two sets once) and, every
        search_every frames, the sets that need it recognized; the points found start tracking.
        When prepare_in_background() started it, this waits for it (and raises its error)."""
        if self._preparing is not None:
            preparing, self._preparing = self._preparing, None
            preparing.result()
        elif self._pending is not None:
            self._prepare()

    def prepare_in_background(self) -> None:
        """prepare_next() on the worker thread (workers.py), while the caller does other work:
        the next observe() or prepare_next() waits for it. The last Observation must not be
        changed meanwhile (the search for sets reads it). The Observations are the same."""
        if self._pending is not None and self._preparing is None:
            self._preparing = worker().submit(self._prepare)

    def _prepare(self) -> None:
        image, tracked, obs, entries, inconsistent, plane_only = self._pending
        self._pending = None
        entering = {}
        for index, H31, new, predicted in entries:
            ids = self.path.sets[index].ids
            fresh = np.array(
                [
                    int(ids[j]) not in entering
                    and self._retry_at.get(int(ids[j]), 0) <= self.frames
                    for j in new
                ]
            )
            if not fresh.any():
                continue
            new, predicted = new[fresh], predicted[fresh]
            located, found = self._register(index, H31, image, new.tolist(), predicted)
            for j, position, ok in zip(new, located, found):
                if ok:
                    entering[int(ids[j])] = position
                else:
                    self._retry_at[int(ids[j])] = self.frames + self.register_retry
        if inconsistent:
            self.tracker.drop(list(inconsistent))
            self._unchecked.difference_update(inconsistent)
        if self.frames % self.search_every == 0:
            located, unchecked = self._recognize(
                image, obs.positions, obs.tracked, obs.visible, plane_only
            )
            for point, position in located.items():
                if point in tracked or point in entering or self._look_alike(obs, point, position):
                    continue
                entering[point] = position
                if point in unchecked:
                    self._unchecked.add(point)
        if entering:
            self.tracker.add(np.array(list(entering.values())), np.array(list(entering)))

    def _look_alike(self, obs: Observation, point: int, pixel: np.ndarray) -> bool:
        """Whether a recognized point lies over look_alike_px from where its set's transfer
        places it: the same texture elsewhere (a poster repeated along the route), not the
        point. A point its transfer does not place is taken as found."""
        index, row = self._row_of[point]
        expected = obs.positions[index][row]
        if not np.all(np.isfinite(expected)):
            return False
        found = self.camera.to_normalized(np.asarray(pixel, float)[None])[0]
        return bool(np.linalg.norm(found - expected) > self.look_alike)


def _too_many(wrong: int, count: int, share: float) -> bool:
    """Whether `wrong` of `count` points is over `share` of them: a transfer is doubted, not its
    points."""
    return wrong > share * count


def _median_sign(signs: np.ndarray) -> float:
    """np.sign(np.median(signs)) of values in {-1, 0, 1}, from their counts instead of a sort
    (NaN when one is NaN): the median of the sorted run -1 ... 0 ... 1 is its middle element, or
    the mean of its two middle ones."""
    n, negative, zero = (
        len(signs),
        int(np.count_nonzero(signs < 0)),
        int(np.count_nonzero(signs == 0)),
    )
    if negative + zero + int(np.count_nonzero(signs > 0)) < n:
        return np.nan
    sorted_at = lambda rank: -1 if rank < negative else 0 if rank < negative + zero else 1
    return float(np.sign(sorted_at((n - 1) // 2) + sorted_at(n // 2)))
