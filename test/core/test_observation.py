"""Perception of the path's sets in rendered frames (observation.py, recognition.py), against the
simulator's exact projections of the points the path images saw."""

import numpy as np

from qvs_nav.core.geometry.homography import estimate_homography
from qvs_nav.core.geometry.pose import pose_from_vector, pose_to_vector
from qvs_nav.core.path import subsample_chained, subsample_spread
from qvs_nav.core.perception.observer import TrackedObserver, _median_sign
from qvs_nav.core.perception.recognition import SetRecognizer
from qvs_nav.core.perception.tracking import track_klt
from qvs_nav.core.perception.transfer import view_geometry
from qvs_nav.eval.route import Route, RunSettings
from qvs_nav.eval.scenarios import load_scenarios
from qvs_nav.resources import config_dir
from qvs_nav.sim import truth

SCENARIOS = load_scenarios(config_dir() / "experiments.yaml")
_routes = {}


def route(name, scenes):
    """The scenario's tracked route: path images rendered at the taught poses, sets matched."""
    if name not in _routes:
        scenario = SCENARIOS[name]
        _routes[name] = Route(scenario, scenes[scenario.scene], RunSettings(), "tracked")
    return _routes[name]


def exact_pixels(r, scene, index, pose):
    """Exact projections into `pose` of the scene points psi_index saw at M_index's points."""
    S, camera = r.path.sets[index], scene.camera
    X, _ = truth.raycast(scene, camera, r.poses[index], camera.to_pixels(S.in_first))
    return truth.project(camera, pose, X)[0], truth.visible(scene, camera, pose, X)


def beside_a_non_planar_set(scenes):
    """exp1's first non-planar set M_i from a view 5 cm beside psi_i: (route, i, the view's pose,
    the exact pixels of M_i's points there, its usable points on its plane, and off it)."""
    r = route("exp1", scenes)
    index = next(i for i, m in enumerate(r.tracked.models) if not m.planar)
    model = r.tracked.models[index]
    pose = r.poses[index].copy()
    pose[:3, 3] += pose[:3, 0] * 0.05
    exact, visible = exact_pixels(r, scenes["object"], index, pose)
    usable = visible & ~model.outliers
    return (
        r,
        index,
        pose,
        exact,
        np.flatnonzero(usable & model.on_plane),
        np.flatnonzero(usable & ~model.on_plane),
    )


class ExactTracker:
    """Stands in for the KLT tracker: reports given positions, records what it is told."""

    def __init__(self, ids, pixels):
        self.ids, self.pixels, self.dropped, self.added = (
            np.asarray(ids),
            np.asarray(pixels, float),
            [],
            [],
        )

    def track(self, image):
        return self.ids.copy(), self.pixels.copy()

    def drop(self, ids):
        self.dropped += list(ids)

    def add(self, pixels, ids):
        self.added += list(ids)


def test_the_median_sign_from_counts_is_the_sign_of_numpys_median():
    """The sign that tells the points behind the camera (_predict), from counts: the same as
    np.sign(np.median) for every mix of -1, 0, 1 (and NaN) of one to eleven values, odd and
    even."""
    rng = np.random.default_rng(0)
    for _ in range(3000):
        signs = rng.choice([-1.0, 0.0, 1.0], rng.integers(1, 12), p=rng.dirichlet([1, 1, 1]))
        if rng.random() < 0.05:
            signs[rng.integers(len(signs))] = np.nan
        expected = np.sign(np.median(signs))
        assert (
            _median_sign(signs) == expected or np.isnan(expected) and np.isnan(_median_sign(signs))
        )
    assert (
        _median_sign(np.array([-1.0, 1.0])) == 0.0
        and _median_sign(np.array([0.0, 1.0, 1.0, -1.0])) == 1.0
    )


def test_chained_subsampling_keeps_the_points_that_continue_into_the_next_set():
    rng = np.random.default_rng(3)
    # psi_1 features 0..99 are matched both to psi_0 (M_0) and to psi_2 (M_1); 100 more of each set
    # are not
    m0 = (np.arange(200), np.arange(200))
    m1 = (np.r_[np.arange(100), np.arange(200, 300)], np.arange(200))
    (a0, b0), (a1, b1) = subsample_chained([m0, m1], 60, rng)
    assert len(a0) == len(a1) == 60
    assert set(zip(a0, b0)) <= set(zip(*m0)) and set(zip(a1, b1)) <= set(zip(*m1))
    # half of each budget goes to the chain: at least 30 points of M_0 continue in M_1 (a uniform
    # choice
    # of 60 in each would share 60 * 100/200 * 60/200 = 9 on average)
    assert len(np.intersect1d(b0, a1)) >= 30


def test_subsampling_spreads_a_clustered_set_over_the_image():
    rng = np.random.default_rng(4)
    # 300 matches in a 30 px patch and 36 spread over a 600 x 420 px image, one per 100 x 70 px
    # cell
    cluster = rng.uniform([300, 200], [330, 230], (300, 2))
    spread = np.array([[50 + 100 * a, 35 + 70 * b] for a in range(6) for b in range(6)], float)
    pixels = np.vstack([cluster, spread + rng.uniform(-20, 20, spread.shape)])
    i1 = np.arange(len(pixels))
    a, b = subsample_spread(i1, i1 + 1000, 60, pixels)
    assert len(a) == 60 and np.all(np.diff(a) > 0) and np.array_equal(b, a + 1000)
    # every cell gives one match per round: the 36 spread ones, then 24 more of the cells with
    # the patch (a random choice would keep 60 * 300 / 336 = 54 of the patch's)
    assert np.isin(np.arange(300, 336), a).all()
    assert (a < 300).sum() == 24
    # the same choice for the image turned by 180 deg about its centre
    turned, _ = subsample_spread(i1, i1 + 1000, 60, np.array([640.0, 480.0]) - pixels)
    assert np.array_equal(turned, a)


def test_klt_from_a_guess_finds_a_point_beyond_its_capture_range(renderers):
    image = renderers["planar"].render(np.array(SCENARIOS["exp4"].start))
    shifted = np.roll(image, 40, axis=1)
    points = np.array([[300.0, 240.0], [340.0, 260.0], [280.0, 200.0]], np.float32)
    lk = dict(maxLevel=0, winSize=(11, 11))
    _, blind = track_klt(image, shifted, points, **lk)
    found, ok = track_klt(image, shifted, points, guess=points + [38.5, 1.5], **lk)
    assert not blind.any()  # 40 px is far outside an 11 px window without a pyramid
    assert ok.all() and np.abs(found - (points + [40, 0])).max() < 0.1


def test_a_set_seen_from_afar_is_recognized_by_its_descriptors(scenes):
    """exp3: at psi_2, 2 m before psi_5 and 0.35 m to the side of it."""
    r = route("exp3", scenes)
    scene = scenes["corridor"]
    start = r.poses[2]
    image = r.renderer.render(start)
    recognizer = SetRecognizer(r.path, r.tracked.models, scene.camera, r.images)
    found, _ = recognizer.find(image, [5])
    S = r.path.sets[5]
    exact, _ = exact_pixels(r, scene, 5, start)
    errors = np.array([np.linalg.norm(found[i] - exact[list(S.ids).index(i)]) for i in found])
    assert len(found) >= 10
    # ORB points are located to about a pixel at their detection scale; 3 px bounds the
    # coarser pyramid levels the far end of the corridor is seen at
    assert np.median(errors) < 1.5 and errors.max() < 3.0


def test_a_tracked_point_that_contradicts_its_set_is_dropped_and_transferred(scenes):
    r = route("exp4", scenes)
    scene, observer = scenes["planar"], r.tracked
    pose = r.poses[0] @ np.diag([1.0, 1, 1, 1])
    pose[0, 3] += 0.05
    exact, visible = exact_pixels(r, scene, 0, pose)
    S = r.path.sets[0]
    tracked = np.flatnonzero(visible)[:40]
    pixels = exact[tracked].copy()
    pixels[0] += [20.0, 0.0]  # a tracking error the tracker itself did not notice
    observer.tracker = ExactTracker(S.ids[tracked], pixels)
    obs = observer.observe(r.renderer.render(pose))
    wrong = tracked[0]
    assert S.ids[wrong] in observer.tracker.dropped and len(observer.tracker.dropped) == 1
    assert not obs.tracked[0][wrong]
    assert (
        np.linalg.norm(
            scene.camera.to_pixels(obs.positions[0][wrong : wrong + 1])[0] - exact[wrong]
        )
        < 1.0
    )


class CheckedRecognizer:
    """Recognizes given points, checked by their set's transfer model (as a look-alike is: the
    copy of a poster fits a homography as well as the poster)."""

    def __init__(self, found: dict):
        self.found = found

    def find(self, image, indices):
        return dict(self.found), set()


def test_a_recognized_point_far_from_where_its_set_is_transferred_is_a_look_alike(
    scenes, monkeypatch
):
    """exp4, 5 cm beside psi_0, M_0 tracked exactly, so M_1 is placed by its transfer. Two
    points of M_1 are recognized: one at its exact projection, one 250 px off (the same poster
    one 0.4 m cell over, at 0.8 m). Only the first starts tracking (observer._look_alike)."""
    r = route("exp4", scenes)
    scene, observer = scenes["planar"], r.tracked
    pose = r.poses[0].copy()
    pose[0, 3] += 0.05
    exact0, visible0 = exact_pixels(r, scene, 0, pose)
    tracked = np.flatnonzero(visible0)
    S0, S1 = r.path.sets[0], r.path.sets[1]
    exact1, visible1 = exact_pixels(r, scene, 1, pose)
    new = [j for j in np.flatnonzero(visible1) if S1.ids[j] not in set(S0.ids.tolist())]
    good, copy = new[0], new[1]
    observer.tracker = ExactTracker(S0.ids[tracked], exact0[tracked])
    monkeypatch.setattr(
        observer,
        "recognizer",
        CheckedRecognizer({S1.ids[good]: exact1[good], S1.ids[copy]: exact1[copy] + [250.0, 0]}),
    )
    monkeypatch.setattr(  # entering points are not registered here: only recognition adds
        observer,
        "_register",
        lambda index, H31, image, new, predicted: (predicted, [False] * len(new)),
    )
    monkeypatch.setattr(observer, "frames", observer.search_every - 1)  # this frame searches
    obs = observer.observe(r.renderer.render(pose))
    assert np.isfinite(obs.positions[1][[good, copy]]).all()  # both placed by M_1's transfer
    assert observer.tracker.added == [S1.ids[good]]


def test_a_fitted_transfer_that_most_tracked_points_contradict_is_doubted_not_the_points(scenes):
    """7 of a set's 8 tracked points 9 px from where its transfer puts them: none is dropped (over
    doubt_share, a quarter), unless the transfer is one not to doubt (chained from a neighbour),
    then the 7 are. One of 40 as far off is dropped; 10 of 40 (a quarter) are, 11 are not."""
    observer, fx = route("exp4", scenes).tracked, scenes["planar"].camera.fx
    current = np.random.default_rng(5).uniform(-0.3, 0.3, (40, 2))

    def dropped(known: int, off: int, doubt: bool = True) -> int:
        k = np.arange(40) < known
        predicted = current.copy()
        predicted[:off] += [9.0 / fx, 0.0]
        return int(
            observer._contradicted(k, np.linalg.norm(predicted - current, axis=1), doubt).sum()
        )

    assert dropped(8, 7) == 0 and dropped(8, 7, doubt=False) == 7
    assert dropped(40, 1) == 1 and dropped(40, 10) == 10 and dropped(40, 11) == 0


def test_a_non_planar_set_without_parallax_in_view_transfers_its_plane_points_only(scenes):
    """exp1's sets see several faces of the box; tracked points on the reference plane alone fix
    3H1 but not c3, so the other faces' points stay unknown rather than being placed wrongly."""
    r = route("exp1", scenes)
    scene, observer = scenes["object"], r.tracked
    index = next(i for i, m in enumerate(observer.models) if not m.planar)
    model, S = observer.models[index], r.path.sets[index]
    pose = r.poses[index]
    exact, visible = exact_pixels(r, scene, index, pose)
    plane = model.on_plane & ~model.outliers & visible
    tracked = np.flatnonzero(plane)[:12]
    observer.tracker = ExactTracker(S.ids[tracked], exact[tracked])
    obs = observer.observe(r.renderer.render(pose))
    positions = scene.camera.to_pixels(np.nan_to_num(obs.positions[index], nan=-1e6))
    transferred = plane & ~obs.tracked[index]
    assert transferred.sum() >= 5
    assert np.linalg.norm(positions[transferred] - exact[transferred], axis=1).max() < 2.0
    off = ~model.on_plane & ~obs.tracked[index]
    assert off.any() and np.all(np.isnan(obs.positions[index][off]))


class RecordingRecognizer:
    """Stands in for the SetRecognizer: records which sets it is asked to search for."""

    def __init__(self):
        self.asked = []

    def find(self, image, indices):
        self.asked += list(indices)
        return {}, set()


def test_a_set_placed_by_its_plane_alone_is_searched_for_by_its_descriptors(scenes, monkeypatch):
    """exp1's last set at psi_18, every point of it in view on its reference plane tracked: no
    epipole, so its points off the plane have no position, and only the recognizer can give
    them one. Neither earlier reason to search applies here: the set is located (over
    located_share of its points placed), it is the last, and every placed point in view is
    tracked. (In tracked exp1 the points off its plane were never placed, the law stalled on
    M_18's 39 points in view, and the final IBVS began on them after 236 iterations.)"""
    r = route("exp1", scenes)
    scene, observer = scenes["object"], r.tracked
    index = r.path.N - 1
    model, S = observer.models[index], r.path.sets[index]
    pose = r.poses[index]
    exact, visible = exact_pixels(r, scene, index, pose)
    plane = model.on_plane & ~model.outliers & visible
    assert not model.planar and plane.mean() >= observer.located_share
    tracked = np.flatnonzero(plane)
    observer.tracker = ExactTracker(S.ids[tracked], exact[tracked])
    spy = RecordingRecognizer()
    monkeypatch.setattr(observer, "recognizer", spy)
    monkeypatch.setattr(observer, "frames", observer.search_every - 1)  # this frame searches
    obs = observer.observe(r.renderer.render(pose))
    assert np.all(np.isnan(obs.positions[index][~model.on_plane]))
    assert index in spy.asked


def test_recognized_points_are_kept_only_where_the_sets_transfer_model_fits_them(scenes):
    """exp1, a view 5 cm beside psi_i: 3 matches on M_i's reference plane (too few for its
    homography) and 7 off it at their exact projections, 3 more off it 40 px from theirs, each
    in its own direction. eq. 4 fitted to all of them (resect_view) keeps the 10 and drops the
    3. With 3 exact matches off the plane instead of 7, and 4 wrong, no model fits the 10: None,
    the matches are not checked (the observer tracks them on probation)."""
    r, index, _, exact, plane, off = beside_a_non_planar_set(scenes)
    scene, observer = scenes["object"], r.tracked
    errors = np.array([[40.0, 0.0], [0.0, -40.0], [-28.0, 28.0], [28.0, 28.0]])
    recognizer = SetRecognizer(r.path, observer.models, scene.camera, r.images)
    right, wrong = np.concatenate([plane[:3], off[:7]]), off[7:10]
    keep = recognizer._consistent(
        index, np.concatenate([right, wrong]), np.vstack([exact[right], exact[wrong] + errors[:3]])
    )
    assert keep.tolist() == [True] * len(right) + [False] * len(wrong)
    right, wrong = np.concatenate([plane[:3], off[:3]]), off[3:7]
    assert (
        recognizer._consistent(
            index, np.concatenate([right, wrong]), np.vstack([exact[right], exact[wrong] + errors])
        )
        is None
    )


class ProbationRecognizer(RecordingRecognizer):
    """Recognizes given points, none of them checked by their set's transfer model."""

    def __init__(self, found: dict):
        super().__init__()
        self.found = found

    def find(self, image, indices):
        super().find(image, indices)
        return dict(self.found), set(self.found)


def test_unchecked_recognized_points_are_shown_only_once_their_sets_transfer_agrees(
    scenes, monkeypatch
):
    """exp1, a view 5 cm beside psi_i. Two points of M_i are recognized unchecked (no model
    fitted their matches), one at its exact projection and one 40 px off, and tracked from the
    next frame. While M_i's transfer cannot be fitted (3 other points tracked), neither is in the
    Observation; once it can (4 on the plane and 8 off it tracked: eq. 4 by resection), the exact
    one is shown as tracked and the wrong one is dropped as its transfer contradicts it, and
    placed where the transfer puts it."""
    r, index, pose, exact, plane, off = beside_a_non_planar_set(scenes)
    scene, observer, S = scenes["object"], r.tracked, r.path.sets[index]
    good, bad = off[0], off[1]
    image = r.renderer.render(pose)
    observer.tracker = ExactTracker(S.ids[plane[:3]], exact[plane[:3]])
    monkeypatch.setattr(
        observer,
        "recognizer",
        ProbationRecognizer({S.ids[good]: exact[good], S.ids[bad]: exact[bad] + [40.0, 0.0]}),
    )
    monkeypatch.setattr(observer, "frames", observer.search_every - 1)  # this frame searches
    observer.observe(image)
    assert set(observer.tracker.added) == {S.ids[good], S.ids[bad]}

    def observe(others):
        rows = np.concatenate([others, [good, bad]])
        observer.tracker = ExactTracker(
            S.ids[rows], np.vstack([exact[others], exact[good], exact[bad] + [40.0, 0.0]])
        )
        return observer.observe(image)

    obs = observe(plane[:3])
    assert (
        not obs.tracked[index][[good, bad]].any()
        and np.isnan(obs.positions[index][[good, bad]]).all()
    )
    obs = observe(np.concatenate([plane[:4], off[2:10]]))
    assert obs.tracked[index][good] and not obs.tracked[index][bad]
    assert observer.tracker.dropped == [S.ids[bad]]
    assert (
        np.linalg.norm(scene.camera.to_pixels(obs.positions[index][bad : bad + 1])[0] - exact[bad])
        < 1.0
    )


def test_entering_points_are_registered_at_their_exact_projection_despite_a_transfer_error(scenes):
    """exp4, M_1 seen from 4 cm beside psi_1: points at the right edge of the image, predicted
    3.6 px off (a transfer error), are found within 0.25 px of their exact projections by KLT
    from psi_1 warped into the view, in the window around them alone."""
    r = route("exp4", scenes)
    scene, camera, observer, index = scenes["planar"], scenes["planar"].camera, r.tracked, 1
    pose = r.poses[index].copy()
    pose[:3, 3] += pose[:3, 0] * 0.04
    exact, visible = exact_pixels(r, scene, index, pose)
    S = r.path.sets[index]
    H31 = estimate_homography(S.in_first[visible], camera.to_normalized(exact[visible]), 1e-3)[0]
    right = np.flatnonzero(visible & (exact[:, 0] > camera.width - 120))[:6]
    assert len(right) >= 4
    predicted = camera.to_normalized(exact[right] + [3.0, -2.0])
    located, found = observer._register(
        index, H31, r.renderer.render(pose), list(right), predicted
    )
    assert (
        found.sum() >= 4
    )  # two of the six, 1 px apart, lie where KLT's forward-backward check fails
    assert np.linalg.norm(located[found] - exact[right][found], axis=1).max() < 0.25


def test_a_non_planar_set_with_few_tracked_points_on_its_plane_is_still_transferred(scenes):
    """exp1, a view 5 cm beside psi_i: 4 tracked points on M_i's reference plane (too few for
    3H1, plane_in_view) and 10 off it, at their exact projections. The resection of eq. 4
    places the set's other points within half a pixel of theirs, as the noise-free transfer
    tests do; without it they would stay unknown."""
    r, index, pose, exact, plane, off = beside_a_non_planar_set(scenes)
    scene, observer, S = scenes["object"], r.tracked, r.path.sets[index]
    usable = np.zeros(len(S), bool)
    usable[np.concatenate([plane, off])] = True
    tracked = np.concatenate([plane[:4], off[:10]])
    observer.tracker = ExactTracker(S.ids[tracked], exact[tracked])
    obs = observer.observe(r.renderer.render(pose))
    transferred = usable & ~obs.tracked[index]
    positions = scene.camera.to_pixels(obs.positions[index][transferred])
    errors = np.linalg.norm(positions - exact[transferred], axis=1)
    assert transferred.sum() >= 20 and np.all(np.isfinite(errors))
    assert errors.max() < 0.5


def test_a_plane_and_epipole_that_the_sets_tracked_points_contradict_give_way_to_the_resection(
    scenes,
):
    """exp1, a view 5 cm beside psi_i: M_i tracked at 6 points on its reference plane, the 6
    nearest one of them (a 21 x 23 px patch) with 0.5 px of tracking noise, and at its 10
    points off the plane, exactly. 3H1 fitted to the patch extrapolates badly, and the
    epipole with it: their transfer puts most of the tracked points over reject_px from where
    they are, and used anyway it placed the untracked points a median 30 px (at most 2,964 px)
    from their projections. The resection fitted to all 16 places them within 2 px (0.9 px
    measured, the noise of the patch carried across the image)."""
    r, index, pose, exact, plane, off = beside_a_non_planar_set(scenes)
    scene, observer, S, model = (
        scenes["object"],
        r.tracked,
        r.path.sets[index],
        r.tracked.models[index],
    )
    patch = plane[np.argsort(np.linalg.norm(exact[plane] - exact[plane[0]], axis=1))[:6]]
    tracked = np.concatenate([patch, off])
    pixels = exact[tracked].copy()
    pixels[:6] += np.random.default_rng(0).normal(0.0, 0.5, (6, 2))
    m1, m3 = S.in_first[tracked], scene.camera.to_normalized(pixels)
    paper = view_geometry(model, m1, m3, tracked, observer.threshold)
    used = observer._parallax_geometry(model, S.in_first, m1, m3, tracked)[:2]
    observer.tracker = ExactTracker(S.ids[tracked], pixels)
    obs = observer.observe(r.renderer.render(pose))
    placed = (
        ~obs.tracked[index] & np.isfinite(obs.positions[index][:, 0]) & np.isfinite(exact[:, 0])
    )
    errors = np.linalg.norm(
        scene.camera.to_pixels(obs.positions[index][placed]) - exact[placed], axis=1
    )
    assert observer._contradicts(model, *paper, m1, m3, tracked) and not observer._contradicts(
        model, *used, m1, m3, tracked
    )
    assert not observer.tracker.dropped and placed.sum() >= 20
    assert errors.max() < 2.0


def test_a_deferred_observation_is_the_same_and_leaves_the_next_frames_work_pending(scenes):
    """exp4 from psi_0 towards psi_2 in 30 frames: observing with `defer` (the tracker node's way,
    prepare_next called after publishing, or left to the next observe) gives the same
    Observations as observing at once, frame by frame, while points enter and sets are
    recognized; before prepare_next the points found in a frame are not tracked yet. So does
    preparing on the worker thread (prepare_in_background, the experiments' way), whose work
    the next observe waits for."""
    r = route("exp4", scenes)
    camera, models = scenes["planar"].camera, r.tracked.models
    at_once, deferred, background = (
        TrackedObserver(r.path, models, camera, r.images) for _ in range(3)
    )
    start, end = pose_to_vector(r.poses[0]), pose_to_vector(r.poses[2])
    added = 0
    for n, s in enumerate(np.linspace(0.0, 1.0, 30)):
        image = r.renderer.render(pose_from_vector((1 - s) * start + s * end))
        a, d, b = (
            at_once.observe(image),
            deferred.observe(image, defer=True),
            background.observe(image, defer=True),
        )
        background.prepare_in_background()
        for field in ("positions", "visible", "tracked"):
            for x, y, z in zip(getattr(a, field), getattr(d, field), getattr(b, field)):
                np.testing.assert_array_equal(x, y)
                np.testing.assert_array_equal(x, z)
        if n % 2:  # on the other frames the next observe runs it
            pending = set(at_once.tracker.ids.tolist()) - set(deferred.tracker.ids.tolist())
            deferred.prepare_next()
            assert np.array_equal(deferred.tracker.ids, at_once.tracker.ids)
            added += bool(pending)
    background.prepare_next()
    assert np.array_equal(background.tracker.ids, at_once.tracker.ids)
    assert added >= 3  # frames whose points found were tracked only after prepare_next


def test_a_point_whose_registration_failed_is_tried_again_only_after_register_retry_frames(scenes):
    """exp4's M_0 from 5 cm beside psi_0, 40 of its points tracked: the others in view enter
    and are registered. When registration finds none of them (a stand-in for it), they are not
    tried again in the next register_retry - 1 frames, then are (and, failing again, held
    back again); a point found is not held back.
    With register_retry 1, every frame tries them (the behaviour before the back-off: on tracked
    exp1, 149 registrations a frame, 88 % of them failing)."""
    r = route("exp4", scenes)
    camera = scenes["planar"].camera
    pose = r.poses[0].copy()
    pose[0, 3] += 0.05
    exact, visible = exact_pixels(r, scenes["planar"], 0, pose)
    S, image = r.path.sets[0], r.renderer.render(pose)
    tracked = np.flatnonzero(visible)[:40]

    def attempts(retry, frames, found=lambda ids: np.zeros(len(ids), bool)):
        observer = TrackedObserver(
            r.path, r.tracked.models, camera, r.images, register_retry=retry
        )
        observer.tracker = ExactTracker(S.ids[tracked], exact[tracked])
        tried = []

        def spy(index, H31, image, new, predicted):
            ids = r.path.sets[index].ids[new]
            tried[-1].update(ids.tolist())
            return camera.to_pixels(predicted), found(ids)

        observer._register = spy
        for _ in range(frames):
            tried.append(set())
            observer.observe(image)
        return tried

    held = attempts(5, 7)
    entering = held[0]
    assert len(entering) >= 5 and not entering & set(S.ids[tracked].tolist())
    assert [entering & t for t in held[1:]] == [set()] * 4 + [
        entering,
        set(),
    ]  # failed again: 5 more
    assert all(entering <= t for t in attempts(1, 3))
    odd = {
        int(i) for i in entering if i % 2
    }  # these are found (and ExactTracker does not track them)
    retried = attempts(5, 2, lambda ids: np.isin(ids, list(odd)))
    assert retried[1] & entering == odd
