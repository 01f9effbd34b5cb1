"""The geometry self-check: each vision-geometry step measured against the simulator's ground
truth.

`qvs-nav selfcheck` (and `make demo`) renders the shipped scenes, then runs feature matching,
KLT tracking, homography decomposition, plane + parallax transfer and the depth ratios on
rendered or exactly projected data, and reports each figure beside the floor it must reach.
"""

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2
import numpy as np

from qvs_nav.core.geometry.homography import (
    decompose_homography,
    estimate_homography,
    normalized_homography,
)
from qvs_nav.core.geometry.pose import look_at, pose_from_vector, relative_motion
from qvs_nav.core.geometry.rotation import angle_between_rotations_deg, angle_between_vectors_deg
from qvs_nav.core.geometry.structure import depth_ratio_tau
from qvs_nav.core.perception import features
from qvs_nav.core.perception.tracking import PointTracker
from qvs_nav.core.perception.transfer import fit_plane_parallax, transfer, view_geometry
from qvs_nav.resources import scene_path
from qvs_nav.sim import truth
from qvs_nav.sim.renderer import Renderer
from qvs_nav.sim.scene import load_scene

# A view of each shipped scene for the rendered overview.
OVERVIEW_POSES = {
    "object": look_at([0.5, -0.5, -0.9], [0.0, 0.0, 0.2]),
    "corridor": pose_from_vector([0.0, 0.0, -0.5, 0.0, 0.2, 0.0]),
    "planar": pose_from_vector([0.0, -0.4, -0.6, 0.0, 0.0, 0.0]),
}


# Two views of the posters 30 degrees apart, orbiting one point at 0.8 m (matching).
_POSTER_TARGET = np.array([0.1, -0.2, 0.0])
PLANAR_PAIR = [
    look_at(_POSTER_TARGET + 0.8 * np.array([np.sin(a), 0.0, -np.cos(a)]), _POSTER_TARGET)
    for a in np.radians([-15, 15])
]
# psi_1, psi_2 and a current view between them, around the object (transfer).
OBJECT_TRIPLET = [
    look_at([-0.3, -0.45, -0.9], [0, 0, 0.2]),
    look_at([0.2, -0.4, -0.75], [0, 0, 0.2]),
    look_at([-0.05, -0.5, -0.8], [0, 0, 0.2]),
]


@dataclass
class Check:
    name: str
    value: float
    floor: str
    passed: bool
    detail: str


def check_matching(scene, renderer) -> Check:
    poses = PLANAR_PAIR
    f1, f2 = (features.detect(renderer.render(p)) for p in poses)
    i1, i2, _ = features.match_and_verify(f1, f2, "homography")
    X, _ = truth.raycast(scene, scene.camera, poses[0], f1.points[i1])
    correct = float(
        np.mean(
            np.linalg.norm(truth.project(scene.camera, poses[1], X)[0] - f2.points[i2], axis=1)
            < 3.0
        )
    )
    return Check(
        "match_verify",
        correct,
        ">= 0.95 correct of >= 50",
        len(i1) >= 50 and correct >= 0.95,
        (
            f"{len(i1)} verified matches between planar views 30 deg apart, {100 * correct:.1f}% "
            f"within 3 px"
        ),
    )


def check_tracking(scene, renderer) -> Check:
    motion = [
        pose_from_vector(
            [
                -0.45 + 0.0025 * k,
                -0.4 + 0.001 * k,
                -0.7 + 0.001 * k,
                0.0005 * k,
                -0.0008 * k,
                0.001 * k,
            ]
        )
        for k in range(101)
    ]
    first = renderer.render(motion[0])
    points = features.corners(first)
    X, plane = truth.raycast(scene, scene.camera, motion[0], points)
    tracker = PointTracker()
    tracker.reset(first)
    ids = tracker.add(points[plane >= 0])
    X = X[plane >= 0]
    for pose in motion[1:]:
        live, positions = tracker.track(renderer.render(pose))
    error = dict(
        zip(
            live,
            np.linalg.norm(
                truth.project(scene.camera, motion[-1], X[live])[0] - positions, axis=1
            ),
        )
    )
    stays = ids[truth.visible(scene, scene.camera, motion[-1], X[ids], margin=5)]
    share = float(np.mean([error.get(i, np.inf) < 1.0 for i in stays]))
    return Check(
        "klt_100_frames",
        share,
        ">= 0.90 within 1 px",
        share >= 0.9,
        (
            f"{len(stays)} points stay in view over 100 frames, {100 * share:.1f}% tracked within "
            f"1 px"
        ),
    )


def check_decomposition(scene) -> Check:
    cam = scene.camera
    pose1 = look_at([-0.1, -0.15, -0.8], [0.1, -0.2, 0.0])
    pose2 = look_at([0.35, -0.3, -0.7], [0.1, -0.2, 0.0])
    X = truth.sample_surface_points(scene, 300, np.random.default_rng(0))
    X = X[truth.visible(scene, cam, pose1, X) & truth.visible(scene, cam, pose2, X)]
    p1, p2 = truth.project(cam, pose1, X)[0], truth.project(cam, pose2, X)[0]
    H, _ = estimate_homography(p1, p2, 1.0)
    best = decompose_homography(
        normalized_homography(H, cam.K), cam.to_normalized(p1), cam.to_normalized(p2)
    )[0]
    R, t = relative_motion(pose1, pose2)
    r_err, t_err = (
        angle_between_rotations_deg(best.R, R),
        angle_between_vectors_deg(best.t_over_d, t),
    )
    return Check(
        "homography_decomposition",
        r_err,
        "R < 0.1 deg, t/d < 1 deg",
        r_err < 0.1 and t_err < 1.0,
        (
            f"R off by {r_err:.2e} deg, t/d direction off by {t_err:.2e} deg ({len(X)} noise-free "
            f"matches)"
        ),
    )


def check_transfer(scene) -> Check:
    cam = scene.camera
    poses = OBJECT_TRIPLET
    rng = np.random.default_rng(0)
    X = np.vstack([truth.sample_surface_points(scene, 200, rng, planes=[0, 1, 2]), scene.points])
    X = X[np.logical_and.reduce([truth.visible(scene, cam, p, X) for p in poses])]
    exact = [truth.project(cam, p, X)[0] for p in poses]
    m = [cam.to_normalized(q) for q in exact]
    model = fit_plane_parallax(m[0], m[1], 1.0 / cam.fx)
    tracked = np.arange(len(X)) % 3 == 0
    H31, c3 = view_geometry(
        model, m[0][tracked], m[2][tracked], np.flatnonzero(tracked), 1.0 / cam.fx
    )
    error = np.linalg.norm(
        cam.to_pixels(transfer(H31, c3, m[0][~tracked], model.beta[~tracked]))
        - exact[2][~tracked],
        axis=1,
    )
    worst = float(error.max())
    return Check(
        "transfer_eq1_4",
        worst,
        "< 0.5 px noise-free",
        worst < 0.5,
        (
            f"{(~tracked).sum()} points of the object transferred into a third view, worst "
            f"{worst:.2e} px"
        ),
    )


def check_depth_ratios(scene) -> Check:
    cam = scene.camera
    pose1, pose2 = (
        look_at([-0.3, -0.4, -0.9], [0, 0, 0.2]),
        look_at([0.2, -0.3, -0.7], [0, 0, 0.2]),
    )
    X = truth.sample_surface_points(scene, 200, np.random.default_rng(1), planes=[0, 1, 2])
    X = X[truth.visible(scene, cam, pose1, X) & truth.visible(scene, cam, pose2, X)]
    R, t = relative_motion(pose1, pose2)
    m1, m2 = (cam.to_normalized(truth.project(cam, p, X)[0]) for p in (pose1, pose2))
    ratio = truth.to_camera(pose2, X)[:, 2] / truth.to_camera(pose1, X)[:, 2]
    worst = float(np.nanmax(np.abs(depth_ratio_tau(R, t, m1, m2) / ratio - 1.0)))
    return Check(
        "depth_ratio_tau_eq5",
        worst,
        "< 1% relative error",
        worst < 0.01,
        f"tau = Z2/Z1 of {len(X)} object points, worst relative error {worst:.2e}",
    )


def render_overview(out: Path) -> list:
    """Write a colour view of each shipped scene under out/scenes/; returns the paths."""
    paths = []
    (out / "scenes").mkdir(parents=True, exist_ok=True)
    for name, pose in OVERVIEW_POSES.items():
        path = out / "scenes" / f"{name}.png"
        cv2.imwrite(str(path), Renderer(load_scene(scene_path(name)), color=True).render(pose))
        paths.append(path)
    return paths


def run(out: Path) -> list:
    """Run every check, write out/selfcheck.json, return the checks."""
    planar, obj = load_scene(scene_path("planar")), load_scene(scene_path("object"))
    renderer = Renderer(planar)
    checks = [
        check_matching(planar, renderer),
        check_tracking(planar, renderer),
        check_decomposition(planar),
        check_transfer(obj),
        check_depth_ratios(obj),
    ]
    out.mkdir(parents=True, exist_ok=True)
    (out / "selfcheck.json").write_text(json.dumps([asdict(c) for c in checks], indent=2))
    return checks
