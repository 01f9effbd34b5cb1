"""The visual memory: teaching, retrieval, graph, on-disk format and planning, against the
simulator's ground truth."""

import json
import shutil
from dataclasses import replace

import numpy as np
import pytest
import scipy.sparse as sp

from qvs_nav.core.errors import LocalizationError, MemoryFormatError, PlanningError
from qvs_nav.core.geometry.pose import make_pose, pose_from_vector, pose_to_vector, relative_motion
from qvs_nav.core.geometry.rotation import (
    angle_between_rotations_deg,
    rotation_from_thetau,
    thetau_from_rotation,
)
from qvs_nav.core.memory import build as build_module
from qvs_nav.core.memory import planning
from qvs_nav.core.memory.build import BuildParams, build_memory, build_memory_dir
from qvs_nav.core.memory.graph import link
from qvs_nav.core.memory.planning import localize, plan
from qvs_nav.core.memory.retrieval import RetrievalIndex
from qvs_nav.core.memory.store import is_current, load_memory
from qvs_nav.core.memory.vocabulary import Vocabulary
from qvs_nav.core.perception import features
from qvs_nav.sim import truth
from qvs_nav.sim.renderer import Renderer
from qvs_nav.sim.scene import parse_scene

SCENES = ("planar", "object", "corridor")


def _frames(renderer, poses):
    return ((renderer.render(p), float(i), pose_to_vector(p)) for i, p in enumerate(poses))


@pytest.fixture(scope="module")
def taught(scenes, renderers, tmp_path_factory):
    """Each scene's teach run as a memory on disk, loaded back: (memory, teach poses)."""
    out = {}
    for name in SCENES:
        route = scenes[name].trajectories["teach"]
        root = tmp_path_factory.mktemp(f"mem_{name}")
        build_memory_dir(
            root,
            _frames(renderers[name], route.poses()),
            scenes[name].camera,
            BuildParams(verification=route.verification),
        )
        out[name] = (load_memory(root), route.poses())
    return out


def test_every_shipped_scene_has_a_teach_trajectory_recorded_at_its_spacing(scenes):
    for scene in scenes.values():
        route = scene.trajectories["teach"]
        poses = route.poses()
        steps = [
            np.linalg.norm(b[:3, 3] - a[:3, 3])
            + route.rotation_scale * np.radians(angle_between_rotations_deg(a[:3, :3], b[:3, :3]))
            for a, b in zip(poses[:-1], poses[1:])
        ]
        assert max(steps) <= route.spacing + 1e-9 and min(steps) > 0.5 * route.spacing
        for waypoint in route.waypoints:  # the route passes through every waypoint
            assert min(np.abs(p - waypoint).max() for p in poses) < 1e-9


def test_vocabulary_assigns_each_descriptor_its_nearest_word_in_hamming_distance():
    rng = np.random.default_rng(3)
    vocabulary = Vocabulary(rng.integers(0, 256, (300, 32), dtype=np.uint8))
    descriptors = rng.integers(0, 256, (200, 32), dtype=np.uint8)
    bits = lambda a: np.unpackbits(a, axis=1).astype(int)
    hamming = np.abs(bits(descriptors)[:, None, :] - bits(vocabulary.words)[None, :, :]).sum(
        axis=2
    )
    words = vocabulary.quantize(descriptors)
    np.testing.assert_array_equal(hamming[np.arange(200), words], hamming.min(axis=1))


def test_inverted_index_score_is_the_l1_score_of_the_tfidf_vectors():
    rng = np.random.default_rng(5)
    K = 500
    images = [rng.integers(0, K, rng.integers(50, 300)) for _ in range(40)]
    index = RetrievalIndex.build(images, K)
    query = np.concatenate([images[7][:100], rng.integers(0, K, 60)])
    dense = lambda words: np.bincount(words, minlength=K) / len(words) * index.idf
    q = dense(query) / dense(query).sum()
    expected = [1 - 0.5 * np.abs(q - dense(w) / dense(w).sum()).sum() for w in images]
    np.testing.assert_allclose(index.scores(query), expected, atol=1e-6)
    # idf = log((N + 1) / N_w) for the words seen, 0 for the others; the ranking puts image 7 first
    documents = np.array([sum(w in set(im) for im in images) for w in range(K)])
    np.testing.assert_allclose(
        index.idf, np.where(documents > 0, np.log(41 / np.maximum(documents, 1)), 0), rtol=1e-6
    )
    assert index.query(query, 3).ids[0] == 7


def test_descriptor_matches_are_opencvs_mutual_ratio_matches(renderers):
    import cv2

    r = renderers["object"]
    f1 = features.detect(r.render(pose_from_vector([0.0, -0.1, -1.2, 0.1, 0.0, 0.0])))
    f2 = features.detect(r.render(pose_from_vector([0.1, -0.1, -1.1, 0.1, -0.1, 0.0])))
    bf = cv2.BFMatcher(cv2.NORM_HAMMING)
    forward = bf.knnMatch(f1.descriptors, f2.descriptors, k=2)
    backward = {m.queryIdx: m.trainIdx for m in bf.match(f2.descriptors, f1.descriptors)}
    expected = {
        (m.queryIdx, m.trainIdx)
        for m, n in forward
        if m.distance < 0.8 * n.distance and backward[m.trainIdx] == m.queryIdx
    }
    got = set(zip(*features.match(f1, f2)))
    assert len(expected) > 100 and len(got ^ expected) <= 0.01 * len(
        expected
    )  # equal up to distance ties


def _query_pose(poses, rng):
    """A pose between two consecutive teach poses, turned by up to 10 degrees about a random
    axis."""
    i, f = rng.integers(len(poses) - 1), rng.uniform()
    a, b = poses[i], poses[i + 1]
    R = a[:3, :3] @ rotation_from_thetau(f * thetau_from_rotation(a[:3, :3].T @ b[:3, :3]))
    axis = rng.normal(size=3)
    R = R @ rotation_from_thetau(axis / np.linalg.norm(axis) * np.radians(rng.uniform(0, 10)))
    return make_pose(R, (1 - f) * a[:3, 3] + f * b[:3, 3])


def _nearest_two(pose, poses):
    """The two teach poses nearest to `pose`: distance in metres plus angle in radians (1 m per
    rad,
    the trajectories' rotation_scale)."""
    d = [
        np.linalg.norm(pose[:3, 3] - p[:3, 3])
        + np.radians(angle_between_rotations_deg(pose[:3, :3], p[:3, :3]))
        for p in poses
    ]
    return set(np.argsort(d)[:2].tolist())


def test_localization_finds_a_nearest_memory_image_for_views_not_in_the_memory(taught, renderers):
    """Issue 4: top-1 one of the two nearest in pose in >= 95% of the queries, top-5 in >= 99%."""
    rng = np.random.default_rng(11)
    top1 = top5 = total = 0
    for name in SCENES:
        memory, poses = taught[name]
        for _ in range(50):
            pose = _query_pose(poses, rng)
            ranked = localize(
                memory, renderers[name].render(pose, gain=rng.uniform(0.8, 1.2)), k=5
            ).ids.tolist()
            near = _nearest_two(pose, poses)
            top1 += ranked[0] in near
            top5 += bool(near & set(ranked))
            total += 1
    assert top1 >= 0.95 * total and top5 >= 0.99 * total, (top1, top5, total)


def test_planar_ranking_uses_the_true_translation_over_plane_distance(taught, renderers):
    """On the planar memory the score is 1 / (1 + |t/d|) of the homography's decomposition: check
    |t/d| against the true motion between the view and each ranked image (d: the view's distance
    to the plane z = 0, along its normal)."""
    memory, poses = taught["planar"]
    view = pose_from_vector([0.05, -0.35, -0.75, 0.08, -0.06, 0.12])
    found = localize(memory, renderers["planar"].render(view), k=3)
    for i, score in zip(found.ids, found.scores):
        R, t = relative_motion(view, pose_from_vector(memory.images[i].pose))
        distance = -view[2, 3]  # of the view's centre from the plane z = 0
        assert 1 / score - 1 == pytest.approx(np.linalg.norm(t) / distance, rel=0.05, abs=0.005)


def test_graph_edges_join_views_whose_verified_matches_are_true_correspondences(taught, scenes):
    """Every edge's matches, raycast into the scene from one taught view and projected into the
    other with the true poses. Homography-verified (planar scene): at least 98% within 3 px.
    Fundamental-verified: a match is only constrained across its epipolar line, and the object's
    views are dominated by one or two faces, which leaves F nearly degenerate: mismatches near
    their line survive (up to 16% on the worst edge, measured with OpenCV's RANSAC and USAC
    alike, ratio 0.7 or 0.8, threshold 1 or 2 px) and ORB points of the coarse pyramid levels sit
    up to ~7 px off along it. Bounds: every edge at least 80% within 10 px and 70% within 3 px;
    the median edge 95% within 10 px and 88% within 3 px."""
    for name in SCENES:
        memory, poses = taught[name]
        assert len(memory.graph.links) >= len(memory) - 1
        within3, within10 = [], []
        for edge in memory.graph.links:
            assert len(edge.in_a) >= memory.min_matches
            share = len(edge.in_a) / min(
                len(memory.features(edge.a)), len(memory.features(edge.b))
            )
            assert edge.weight == pytest.approx(1 / share)
            X, _ = truth.raycast(
                scenes[name],
                memory.camera,
                poses[edge.a],
                memory.features(edge.a).points[edge.in_a],
            )
            seen = ~np.isnan(
                X[:, 0]
            )  # the object's free points (up to half the matches seen from above) are not planes
            projected, _ = truth.project(memory.camera, poses[edge.b], X[seen])
            error = np.linalg.norm(
                projected - memory.features(edge.b).points[edge.in_b][seen], axis=1
            )
            assert seen.mean() >= 0.4 and np.mean(error < 10.0) >= 0.8, (name, edge.a, edge.b)
            within3.append(np.mean(error < 3.0))
            within10.append(np.mean(error < 10.0))
        if memory.verification == "homography":
            assert min(within3) >= 0.98, name
        else:
            assert (
                min(within3) >= 0.7 and np.median(within3) >= 0.88 and np.median(within10) >= 0.95
            ), name


def test_candidate_pairs_come_from_retrieval_and_the_teach_order_not_all_pairs(taught):
    memory, _ = taught["object"]
    words = [memory.image_words(i) for i in range(len(memory))]
    pairs = build_module.candidate_pairs(memory.index, words, 3, sequence=2)
    n = len(memory)
    assert len(pairs) <= (3 + 2) * n < n * (n - 1) // 2
    assert all(a < b for a, b in pairs)
    # every image with the two recorded after it, whatever retrieval ranks
    assert {(a, a + 1) for a in range(n - 1)} | {(a, a + 2) for a in range(n - 2)} <= set(pairs)
    by_retrieval = build_module.candidate_pairs(memory.index, words, 3, sequence=0)
    assert set(by_retrieval) < set(pairs)


def _repeated_poster_route():
    """Six posters in a row on z = 0, the first repeated as the last, 2 m on; the camera 0.8 m
    over them (a footprint 1.02 m wide) taught along the row every 0.1 m."""
    photos = ["astronaut", "coffee", "chelsea", "rocket", "motorcycle_left", "astronaut"]
    posters = [
        {
            "name": f"poster{i}",
            "corners": [[0.4 * i, -0.2, 0], [0.4 * i + 0.4, -0.2, 0], [0.4 * i + 0.4, 0.2, 0],
                        [0.4 * i, 0.2, 0]],
            "texture": {"photo": photo},
        }
        for i, photo in enumerate(photos)
    ]  # fmt: skip
    scene = parse_scene({"name": "repeated", "planes": posters})
    return scene, [make_pose(np.eye(3), [x, 0.0, -0.8]) for x in np.arange(0.2, 2.21, 0.1)]


def test_a_repeated_poster_gives_no_edge_between_views_that_cannot_overlap():
    """Views 2 m apart both see the whole astronaut: their verified homography is near the
    identity, while the chain of consecutive edges says that they are 2 m apart
    (graph.against_the_sequence). With the check off the look-alike edges are there."""
    scene, poses = _repeated_poster_route()
    footprint = scene.camera.width / scene.camera.fx * 0.8
    apart = (
        lambda memory: [  # noqa: E731
            (e.a, e.b)
            for e in memory.graph.links
            if np.linalg.norm(poses[e.a][:3, 3] - poses[e.b][:3, 3]) > footprint
        ]
    )
    params = BuildParams(verification="homography")
    renderer = Renderer(scene)
    unchecked = build_memory(
        _frames(renderer, poses), scene.camera, replace(params, chain_tolerance=1e9)
    )
    checked = build_memory(_frames(renderer, poses), scene.camera, params)
    assert apart(unchecked), "the scene must give look-alike edges for the check to drop"
    assert apart(checked) == []
    # the edges within the footprint are all kept: the route is not cut
    assert {(e.a, e.b) for e in checked.graph.links} == {
        (e.a, e.b) for e in unchecked.graph.links if (e.a, e.b) not in apart(unchecked)
    }
    # and the plan from one end to the other follows the row
    nodes = checked.graph.shortest_path(0, len(poses) - 1)
    assert all(
        np.linalg.norm(poses[a][:3, 3] - poses[b][:3, 3]) < footprint
        for a, b in zip(nodes[:-1], nodes[1:])
    )


def test_a_view_links_only_to_the_place_of_its_best_verified_image(monkeypatch):
    """A view over one copy of the repeated poster verifies against images of the other copy
    too; planning.localize keeps the links within PLACE_HOPS of its best-verified image only,
    so the view joins the graph in one place. Without the rule a link reaches the other end."""
    scene, poses = _repeated_poster_route()
    renderer = Renderer(scene)
    memory = build_memory(
        _frames(renderer, poses), scene.camera, BuildParams(verification="homography")
    )
    footprint = scene.camera.width / scene.camera.fx * 0.8
    views = [make_pose(np.eye(3), [x, 0.03, -0.78]) for x in (0.25, 2.15)]

    def farthest_link(view):
        found = localize(memory, renderer.render(view), k=5)
        return max(
            np.linalg.norm(poses[int(i)][:3, 3] - view[:3, 3])
            for i, edge in zip(found.ids, found.links)
            if edge is not None
        )

    assert all(farthest_link(view) < footprint for view in views)
    monkeypatch.setattr(planning, "PLACE_HOPS", len(poses))
    assert any(farthest_link(view) > footprint for view in views)


def test_two_new_views_of_a_repeated_poster_are_not_joined_directly():
    """A start view over the first astronaut and a goal view over its copy 1.9 m on share a
    verified homography; planning.plan joins two new views directly only when they are
    localized in one place of the graph, so the plan follows the row."""
    scene, poses = _repeated_poster_route()
    renderer = Renderer(scene)
    memory = build_memory(
        _frames(renderer, poses), scene.camera, BuildParams(verification="homography")
    )
    start, goal = (renderer.render(make_pose(np.eye(3), [x, 0.02, -0.8])) for x in (0.25, 2.15))
    found = [features.detect(image) for image in (start, goal)]
    assert link(*found, 0, 1, "homography", memory.min_matches) is not None  # they would join
    planned = plan(memory, start, goal)
    assert len(planned.nodes) > 3 and planned.nodes[0] == "start" and planned.nodes[-1] == "goal"


def test_every_taught_memory_plans_between_any_two_of_its_views(taught):
    for name in SCENES:
        memory, poses = taught[name]
        assert memory.graph.components().max() == 0, name
        for a in range(len(memory)):
            for b in range(len(memory)):
                if a != b:
                    nodes = memory.graph.shortest_path(a, b)
                    assert nodes[0] == a and nodes[-1] == b
                    assert all(
                        memory.graph.between(u, v) is not None
                        for u, v in zip(nodes[:-1], nodes[1:])
                    )


def test_plan_between_new_views_inserts_them_and_returns_consistent_sets(
    taught, renderers, scenes
):
    memory, poses = taught["planar"]
    start = pose_from_vector([-0.55, -0.38, -0.78, 0.02, -0.03, 0.1])
    goal = pose_from_vector([0.62, 0.75, -0.8, 0.0, 0.0, -0.1])
    planned = plan(memory, renderers["planar"].render(start), renderers["planar"].render(goal))
    summary = planned.summary()
    assert summary["path"][0] == "start" and summary["path"][-1] == "goal"
    assert (
        len(summary["sets"]) == len(summary["path"]) - 1
        and min(summary["sets"]) >= memory.min_matches
    )
    # each M_i: both sides are views of the same scene points (the taught/true poses of the path)
    truth_poses = [start] + [pose_from_vector(p) for p in planned.path.poses[1:-1]] + [goal]
    camera = memory.camera
    for i, S in enumerate(planned.path.sets):
        X, _ = truth.raycast(
            scenes["planar"], camera, truth_poses[i], camera.to_pixels(S.in_first)
        )
        projected, _ = truth.project(camera, truth_poses[i + 1], X)
        error = np.linalg.norm(
            projected - camera.to_pixels(S.in_next), axis=1
        )  # NaN: off the posters
        assert (
            np.mean(np.isnan(error)) < 0.05
            and np.nanmedian(error) < 1.0
            and np.nanpercentile(error, 90) < 2.0
        )
        assert planned.models[i].planar  # the posters are one plane
    # a point seen in consecutive sets keeps its id
    shared = set(planned.path.sets[0].ids) & set(planned.path.sets[1].ids)
    assert len(shared) > 10


def test_two_new_views_that_see_each_other_are_joined_directly(taught, renderers):
    """A direct start-goal link (one step, weight >= 1) is shorter than any path through the
    memory (two steps at least): the path is [start, goal] and its one set is their matches."""
    memory, _ = taught["planar"]
    render = renderers["planar"].render
    planned = plan(
        memory,
        render(pose_from_vector([-0.5, -0.4, -0.8, 0, 0, 0])),
        render(pose_from_vector([-0.45, -0.4, -0.8, 0, 0, 0])),
    )
    assert planned.nodes == ["start", "goal"]
    shift = (
        planned.path.sets[0].in_next - planned.path.sets[0].in_first
    )  # 0.05 m at 0.8 m: -0.0625
    assert len(shift) >= memory.min_matches and np.median(shift[:, 0]) == pytest.approx(
        -0.0625, abs=0.002
    )


def test_a_view_of_nothing_cannot_be_localized_and_says_which_end(taught, renderers):
    memory, _ = taught["planar"]
    blank = np.full((480, 640), 30, np.uint8)
    with pytest.raises(
        LocalizationError, match="the goal view cannot be localized.*best retrieval score"
    ):
        plan(memory, 0, blank)
    with pytest.raises(LocalizationError, match="memory image 99 does not exist"):
        plan(memory, 99, 0)


def test_a_goal_in_another_component_fails_with_the_component_sizes(scenes, renderers, tmp_path):
    """The start of the L's bar and the end of its foot, taught without the route between them."""
    poses = scenes["planar"].trajectories["teach"].poses()
    memory = build_memory(
        list(_frames(renderers["planar"], poses[:3] + poses[-4:])),
        scenes["planar"].camera,
        BuildParams(verification="homography"),
    )
    assert sorted(np.bincount(memory.graph.components()).tolist()) == [3, 4]
    with pytest.raises(
        PlanningError,
        match=r"start is in component \d \(3 images\).*goal in component \d \(4 images\)",
    ):
        plan(memory, 0, 5)


# -- the memory on disk -------------------------------------------------------------------------


def test_a_loaded_memory_is_the_built_one(scenes, renderers, tmp_path):
    poses = scenes["planar"].trajectories["teach"].poses()[:4]
    built = build_memory_dir(
        tmp_path / "m", _frames(renderers["planar"], poses), scenes["planar"].camera
    )
    loaded = load_memory(tmp_path / "m")
    for key in ("points", "descriptors", "words", "offsets"):
        np.testing.assert_array_equal(getattr(loaded, key), getattr(built, key))
    assert (loaded.index.vectors != built.index.vectors).nnz == 0
    assert [(edge.a, edge.b, edge.weight) for edge in loaded.graph.links] == [
        (edge.a, edge.b, edge.weight) for edge in built.graph.links
    ]
    np.testing.assert_array_equal(loaded.image(2), renderers["planar"].render(poses[2]))
    np.testing.assert_allclose(loaded.images[3].pose, pose_to_vector(poses[3]))
    manifest = json.loads((tmp_path / "m" / "memory.json").read_text())
    assert manifest["version"] == 2 and manifest["counts"]["images"] == 4


def test_an_interrupted_build_leaves_the_previous_memory_intact(
    scenes, renderers, tmp_path, monkeypatch
):
    root = tmp_path / "m"
    poses = scenes["planar"].trajectories["teach"].poses()
    build_memory_dir(root, _frames(renderers["planar"], poses[:3]), scenes["planar"].camera)
    before = {p.relative_to(root): p.read_bytes() for p in root.rglob("*") if p.is_file()}

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(build_module, "link", interrupted)
    with pytest.raises(KeyboardInterrupt):
        build_memory_dir(root, _frames(renderers["planar"], poses[3:8]), scenes["planar"].camera)
    after = {p.relative_to(root): p.read_bytes() for p in root.rglob("*") if p.is_file()}
    assert after == before  # nothing added, nothing changed
    assert len(load_memory(root)) == 3


@pytest.fixture
def small_memory(scenes, renderers, tmp_path):
    root = tmp_path / "m"
    build_memory_dir(
        root,
        _frames(renderers["planar"], scenes["planar"].trajectories["teach"].poses()[:3]),
        scenes["planar"].camera,
    )
    return root, root / json.loads((root / "memory.json").read_text())["data"]


def _edit_manifest(root, change):
    manifest = json.loads((root / "memory.json").read_text())
    change(manifest)
    (root / "memory.json").write_text(json.dumps(manifest))


def test_a_missing_manifest_names_the_file(tmp_path):
    with pytest.raises(MemoryFormatError, match=r"memory\.json: missing"):
        load_memory(tmp_path)


def test_a_version_mismatch_names_the_manifest_and_both_versions(small_memory):
    """Version 1 (ORB's own keypoint positions, up to 1.3 px off the pixels' centres) is refused
    like any other, and caches holding it are rebuilt (is_current)."""
    root, _ = small_memory
    assert is_current(root)
    for version in (1, 7):
        _edit_manifest(root, lambda m: m.update(version=version))
        with pytest.raises(
            MemoryFormatError,
            match=rf"memory\.json: format version {version}, this qvs_nav reads version 2",
        ):
            load_memory(root)
        assert not is_current(root)


def test_a_truncated_array_file_names_the_file(small_memory):
    root, data = small_memory
    path = data / "features.npz"
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.raises(MemoryFormatError, match=r"features\.npz: truncated or corrupt"):
        load_memory(root)


def test_an_image_count_that_disagrees_with_the_index_is_reported(small_memory):
    root, _ = small_memory

    def drop_one(manifest):
        manifest["images"].pop()
        manifest["counts"]["images"] -= 1

    _edit_manifest(root, drop_one)
    with pytest.raises(
        MemoryFormatError, match=r"features\.npz: offsets has 4 entries for 2 images"
    ):
        load_memory(root)


def test_a_missing_image_or_array_file_is_named(small_memory):
    root, data = small_memory
    (data / "images" / "000001.png").unlink()
    with pytest.raises(
        MemoryFormatError, match=r"000001\.png: image file of memory image 1 missing"
    ):
        load_memory(root)
    shutil.rmtree(data / "images")
    (data / "graph.npz").unlink()
    with pytest.raises(MemoryFormatError, match=r"graph\.npz: missing file"):
        load_memory(root)


def test_arrays_load_without_pickle(small_memory):
    """An object array (which would need pickle, and can run code) is refused, naming the file."""
    root, data = small_memory
    with np.load(data / "index.npz") as npz:
        arrays = dict(npz)
    arrays["idf"] = np.array([object()] * 3, dtype=object)
    with open(data / "index.npz", "wb") as f:
        np.savez(f, **arrays)
    with pytest.raises(MemoryFormatError, match=r"index\.npz"):
        load_memory(root)


def test_tfidf_vectors_are_stored_as_sparse_rows(small_memory):
    memory = load_memory(small_memory[0])
    assert sp.isspmatrix_csr(memory.index.vectors) and memory.index.vectors.shape == (
        3,
        len(memory.vocabulary),
    )
    np.testing.assert_allclose(memory.index.vectors.sum(axis=1).A.ravel(), 1.0, rtol=1e-5)


def test_large_vocabularies_assign_words_through_an_inverted_file(renderers):
    """From 4096 words on, the word is searched among the words of the 4 nearest of 64 lists:
    most descriptors (measured 91 % on the 10,000-image benchmark memory) get their exact nearest
    word, the others one a few bits further, and the same descriptor always the same word."""
    from qvs_nav.core.memory.vocabulary import APPROXIMATE_FROM, train_vocabulary

    rng = np.random.default_rng(2)
    route = [
        pose_from_vector([x, y, -0.8, 0.0, 0.0, 0.0])
        for x in np.linspace(-0.6, 0.6, 10)
        for y in np.linspace(-0.4, 0.8, 8)
    ]
    descriptors = np.concatenate(
        [features.detect(renderers["planar"].render(p)).descriptors for p in route]
    )
    vocabulary = train_vocabulary(descriptors[: 10 * APPROXIMATE_FROM], size=APPROXIMATE_FROM)
    assert len(vocabulary) == APPROXIMATE_FROM
    held_out = descriptors[10 * APPROXIMATE_FROM :][
        rng.choice(len(descriptors) - 10 * APPROXIMATE_FROM, 500, False)
    ]
    bits = lambda a: np.unpackbits(a, axis=1).astype(np.int16)
    hamming = np.abs(bits(held_out)[:, None, :] - bits(vocabulary.words)[None, :, :]).sum(axis=2)
    words = vocabulary.quantize(held_out)
    excess = hamming[np.arange(len(words)), words] - hamming.min(axis=1)
    assert (
        np.mean(excess == 0) >= 0.8 and np.median(excess) == 0 and np.percentile(excess, 95) <= 12
    )
    np.testing.assert_array_equal(Vocabulary(vocabulary.words).quantize(held_out), words)


@pytest.mark.parametrize(
    "change, field",
    [
        (lambda m: m["images"][1].update(stamp="x"), r"images\[1\]\.stamp"),
        (lambda m: m.update(counts=[]), r"counts: expected a mapping"),
        (lambda m: m.update(min_matches=None), r"min_matches: expected a whole number"),
        (lambda m: m.update(verification=3), r"verification"),
        (lambda m: m.update(data="/etc"), r"data: expected the name of a folder"),
        (lambda m: m.update(data=".."), r"data: expected the name of a folder"),
        (lambda m: m["images"][0].update(file="/etc/passwd"), r"images\[0\]\.file"),
        (lambda m: m["images"][0].update(file="../../x.png"), r"images\[0\]\.file"),
        (lambda m: m["images"][2].update(pose=[0, 0, "a", 0, 0, 0]), r"images\[2\]\.pose"),
        (lambda m: m.update(images={}), r"images: expected a list"),
        (lambda m: m.update(camera={"fx": "x"}), r"camera"),
    ],
)
def test_a_manifest_field_of_the_wrong_type_or_value_is_named(small_memory, change, field):
    root, _ = small_memory
    _edit_manifest(root, change)
    with pytest.raises(MemoryFormatError, match=r"memory\.json: " + field):
        load_memory(root)


def test_a_match_naming_a_feature_past_its_image_is_refused(small_memory):
    root, data = small_memory
    with np.load(data / "graph.npz") as npz:
        arrays = dict(npz)
    assert len(arrays["matches"])
    arrays["matches"][-1, 1] = 10**6
    with open(data / "graph.npz", "wb") as f:
        np.savez(f, **arrays)
    with pytest.raises(MemoryFormatError, match=r"graph\.npz: matches name features outside"):
        load_memory(root)


def test_a_memory_is_not_written_into_a_directory_of_other_files(scenes, renderers, tmp_path):
    """teach --out and memory build --out into a folder that is not a memory: refused, and the
    folder's files (one named like a memory generation among them) are left as they were."""
    folder = tmp_path / "photos"
    (folder / "data-keep").mkdir(parents=True)
    (folder / "data-keep" / "a.txt").write_text("mine")
    (folder / "b.txt").write_text("mine too")
    frames = _frames(renderers["planar"], scenes["planar"].trajectories["teach"].poses()[:2])
    with pytest.raises(MemoryFormatError, match="is not a visual memory"):
        build_memory_dir(folder, frames, scenes["planar"].camera)
    assert sorted(p.name for p in folder.rglob("*")) == ["a.txt", "b.txt", "data-keep"]
    empty = tmp_path / "empty"
    empty.mkdir()
    build_memory_dir(empty, frames, scenes["planar"].camera)  # an empty folder is fine
    assert len(load_memory(empty)) == 2


def test_a_memory_built_on_other_cores_or_a_dask_cluster_is_the_one_built_here(
    scenes, renderers, monkeypatch
):
    """The planar teach run's graph verified here, on two spawned processes
    (parallel.local) and on a local Dask cluster of two worker processes (parallel.dask, the
    path a cluster of machines takes): the same links, matches, weights and matrices, bit for
    bit, in the same order."""
    from distributed import LocalCluster

    from qvs_nav.core.memory import parallel

    monkeypatch.setattr(parallel, "LOCAL_FROM", 1)  # this small memory's pairs go out too
    poses = scenes["planar"].trajectories["teach"].poses()
    frames = [(renderers["planar"].render(p), float(i), None) for i, p in enumerate(poses)]
    camera, params = scenes["planar"].camera, BuildParams(verification="homography")
    here = build_memory(frames, camera, params).graph.links
    with parallel.local(2) as mapper:
        cores = build_memory(frames, camera, params, mapper=mapper).graph.links
    with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster:
        with parallel.dask(cluster.scheduler_address) as mapper:
            cluster_links = build_memory(frames, camera, params, mapper=mapper).graph.links
    assert len(here) > 10
    for links in (cores, cluster_links):
        assert [(e.a, e.b) for e in links] == [(e.a, e.b) for e in here]
        for mine, theirs in zip(links, here):
            np.testing.assert_array_equal(mine.in_a, theirs.in_a)
            np.testing.assert_array_equal(mine.in_b, theirs.in_b)
            np.testing.assert_array_equal(mine.model, theirs.model)
            assert mine.weight == theirs.weight
