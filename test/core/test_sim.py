"""The simulator against its own exact geometry: rendering, clipping, scene validation,
kinematics."""

import dataclasses

import cv2
import numpy as np
import pytest
import yaml

from qvs_nav.core.errors import SceneFileError
from qvs_nav.core.geometry.pose import look_at, pose_from_vector
from qvs_nav.sim import truth
from qvs_nav.sim.renderer import Renderer
from qvs_nav.sim.robot import dof_mask, integrate
from qvs_nav.sim.scene import load_scene, parse_scene


def texture_reference(scene, renderer, pose, pixels):
    """Grey level each pixel should show: the plane hit by its ray, sampled bilinearly in its
    texture."""
    X, index = truth.raycast(scene, scene.camera, pose, pixels)
    out = np.full(len(pixels), np.nan)
    for k in np.unique(index[index >= 0]):
        plane = scene.planes[k]
        sel = index == k
        rel = X[sel] - plane.origin
        s = rel @ plane.axis_u / (plane.axis_u @ plane.axis_u)
        t = rel @ plane.axis_v / (plane.axis_v @ plane.axis_v)
        gray = cv2.cvtColor(plane.texture, cv2.COLOR_BGR2GRAY)
        out[sel] = cv2.remap(
            gray, s.astype(np.float32)[None], t.astype(np.float32)[None], cv2.INTER_LINEAR
        )[0]
    return out, index


def interior_pixels(scene, pose, rng, n=400, margin=3):
    """Random pixels whose 7x7 neighbourhood sees a single plane (away from plane edges)."""
    cam = scene.camera
    pix = np.column_stack(
        [
            rng.uniform(margin, cam.width - 1 - margin, n),
            rng.uniform(margin, cam.height - 1 - margin, n),
        ]
    )
    _, index = truth.raycast(scene, cam, pose, pix)
    same = index >= 0
    for dx, dy in [
        (-margin, 0),
        (margin, 0),
        (0, -margin),
        (0, margin),
        (-margin, -margin),
        (margin, margin),
    ]:
        same &= truth.raycast(scene, cam, pose, pix + [dx, dy])[1] == index
    return pix[same]


@pytest.mark.parametrize(
    "name,pose",
    [
        ("planar", pose_from_vector([-0.6, -0.4, -0.35, 0, 0, 0])),
        ("planar", look_at([-0.55, -0.35, -0.22], [-0.45, -0.4, 0.0])),
        ("object", look_at([0.4, -0.1, -0.15], [0.25, 0.0, 0.1])),
        ("object", look_at([0.2, -0.3, -0.15], [0.1, -0.15, 0.05])),
    ],
)
def test_rendered_pixels_show_the_texture_the_ray_hits(scenes, name, pose):
    """Close views, so every plane is drawn from its finest mip level, as the reference samples."""
    scene = dataclasses.replace(scenes[name], points=np.zeros((0, 3)))
    image = Renderer(scene, blur_sigma=0.0).render(pose)
    pix = interior_pixels(scene, pose, np.random.default_rng(4))
    assert len(pix) > 100
    expected, _ = texture_reference(scene, None, pose, pix)
    got = image[np.round(pix[:, 1]).astype(int), np.round(pix[:, 0]).astype(int)]
    # rendered at integer pixel centres: compare with the reference at the same centres
    expected, _ = texture_reference(scene, None, pose, np.round(pix))
    diff = np.abs(got.astype(float) - expected)
    # OpenCV warps with 5-bit interpolation weights and rounds to uint8: a few grey levels at most
    assert np.median(diff) <= 1.0
    assert np.percentile(diff, 99) <= 4.0


def floor_only(scenes):
    data = {
        "name": "floor",
        "planes": [
            {
                "corners": [[-2, 0.3, 5], [2, 0.3, 5], [2, 0.3, -5], [-2, 0.3, -5]],
                "texture": {"procedural": "blobs", "seed": 1},
            }
        ],
        "background": 0,
    }
    return parse_scene(data, "floor.yaml")


def test_plane_behind_the_camera_is_clipped_not_mirrored_above_the_horizon(scenes):
    scene = floor_only(scenes)
    image = Renderer(scene, blur_sigma=0.0).render(np.eye(4))
    horizon = int(scene.camera.cy)
    # the floor (y = 0.3, below the camera) projects strictly below the horizon; its part behind
    # the camera would project above it if it were not clipped at the near plane
    assert np.all(image[: horizon - 1] == 0)
    # rows 100 px below the horizon see the floor within 1.5 m, well inside its extent
    assert np.all(image[horizon + 100 :] > 0)


def test_one_sided_faces_are_culled_and_near_faces_hide_far_ones(scenes):
    scene = scenes["object"]
    pose = look_at([0.0, -0.05, -0.8], [0.0, 0.0, 0.2])
    image = Renderer(scene, blur_sigma=0.0).render(pose)
    pix = interior_pixels(scene, pose, np.random.default_rng(5))
    expected, index = texture_reference(scene, None, pose, np.round(pix))
    names = {scene.planes[i].name for i in index}
    assert names <= {"front", "top", "bottom"}, names
    got = image[np.round(pix[:, 1]).astype(int), np.round(pix[:, 0]).astype(int)]
    assert np.median(np.abs(got - expected)) <= 1.0


def test_gain_and_noise(renderers):
    r = renderers["planar"]
    pose = pose_from_vector([0.0, -0.4, -0.6, 0, 0, 0])
    clean = r.render(pose).astype(float)
    dim = r.render(pose, gain=0.8).astype(float)
    assert np.mean(dim) == pytest.approx(0.8 * np.mean(clean), abs=0.6)
    noisy = r.render(pose, noise_sigma=3.0, rng=np.random.default_rng(0)).astype(float)
    assert np.std(noisy - clean) == pytest.approx(3.0, rel=0.05)


def test_free_points_are_drawn_as_corners_at_their_projection(scenes):
    scene = scenes["object"]
    pose = look_at([0.0, -0.1, -0.9], [0.0, 0.0, 0.2])
    image = Renderer(scene, blur_sigma=0.0).render(pose)
    pix, _ = truth.project(scene.camera, pose, scene.points)
    shown = truth.visible(scene, scene.camera, pose, scene.points, margin=10)
    corners = cv2.goodFeaturesToTrack(image, 400, 0.01, 3).reshape(-1, 2)
    nearest = np.min(np.linalg.norm(pix[shown][:, None] - corners[None], axis=2), axis=1)
    assert shown.sum() >= 6
    assert np.all(nearest < 1.5)


@pytest.mark.parametrize(
    "patch,field,message",
    [
        ({"planes": []}, "planes", "non-empty list"),
        ({"name": None}, "name", "missing field"),
        ({"planes": [{"texture": {"photo": "coffee"}}]}, "planes[0].corners", "missing field"),
        (
            {
                "planes": [
                    {
                        "corners": [[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]],
                        "texture": {"photo": "coffee"},
                    }
                ]
            },
            "planes[0].corners",
            "collinear",
        ),
        (
            {
                "planes": [
                    {
                        "corners": [[0, 0, 0], [1, 0, 0], [1, 1, 0.2], [0, 1, 0]],
                        "texture": {"photo": "coffee"},
                    }
                ]
            },
            "planes[0].corners",
            "parallelogram",
        ),
        (
            {
                "planes": [
                    {
                        "corners": [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]],
                        "texture": {"file": "missing.png"},
                    }
                ]
            },
            "planes[0].texture.file",
            "cannot read",
        ),
        (
            {
                "planes": [
                    {
                        "corners": [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]],
                        "texture": {"photo": "nope"},
                    }
                ]
            },
            "planes[0].texture.photo",
            "unknown photograph",
        ),
        (
            {
                "planes": [
                    {"corners": [[0, 0], [1, 0], [1, 1], [0, 1]], "texture": {"photo": "coffee"}}
                ]
            },
            "planes[0].corners",
            "triples",
        ),
        ({"colour": 3}, "<root>", "unknown keys"),
    ],
)
def test_invalid_scene_files_name_the_file_and_the_field(tmp_path, patch, field, message):
    data = {
        "name": "bad",
        "planes": [
            {
                "corners": [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]],
                "texture": {"photo": "coffee"},
            }
        ],
    }
    data.update(patch)
    data = {k: v for k, v in data.items() if v is not None}
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(SceneFileError) as err:
        load_scene(path)
    assert str(path) in str(err.value) and field in str(err.value) and message in str(err.value)
    assert err.value.field == field


def test_unreadable_texture_file_that_exists(tmp_path):
    (tmp_path / "broken.png").write_bytes(b"not a png")
    path = tmp_path / "s.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                "name": "s",
                "planes": [
                    {
                        "corners": [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]],
                        "texture": {"file": "broken.png"},
                    }
                ],
            }
        )
    )
    with pytest.raises(
        SceneFileError, match="planes\\[0\\].texture.file: cannot read texture image"
    ):
        load_scene(path)


def test_texture_file_is_resolved_next_to_the_scene(tmp_path):
    cv2.imwrite(str(tmp_path / "t.png"), np.full((32, 32, 3), 200, np.uint8))
    path = tmp_path / "s.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                "name": "s",
                "planes": [
                    {
                        "corners": [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]],
                        "texture": {"file": "t.png"},
                    }
                ],
            }
        )
    )
    assert load_scene(path).planes[0].texture.shape == (32, 32, 3)


def test_planar_robot_keeps_its_height_roll_and_pitch_exactly():
    pose = pose_from_vector([0.1, 0.0, -0.5, 0.0, 0.3, 0.0])
    rng = np.random.default_rng(6)
    for _ in range(200):
        pose = integrate(pose, rng.normal(size=6), 0.05, "planar")
    assert pose[1, 3] == 0.0
    assert pose[1, 0] == 0.0 and pose[1, 2] == 0.0 and pose[0, 1] == 0.0 and pose[2, 1] == 0.0
    assert pose[1, 1] == 1.0


def test_five_dof_camera_ignores_the_optical_axis_rotation():
    pose = pose_from_vector([0.0, 0.0, -1.0, 0.1, 0.0, 0.0])
    twist = np.array([0.1, -0.2, 0.3, 0.2, -0.1, 0.9])
    masked = twist * dof_mask("camera5")
    assert masked[5] == 0.0
    np.testing.assert_array_equal(
        integrate(pose, twist, 0.1, "camera5"), integrate(pose, masked, 0.1, "arm6")
    )


def test_integration_follows_the_twist_to_first_order():
    """(T(h) - T) / h -> T [xi]^ : the camera moves by its camera-frame twist."""
    pose = pose_from_vector([0.2, -0.1, -0.8, 0.1, 0.2, -0.3])
    twist = np.array([0.1, -0.2, 0.3, 0.2, -0.1, 0.4])
    h = 1e-6
    derivative = (integrate(pose, twist, h) - pose) / h
    hat = np.zeros((4, 4))
    hat[:3, :3] = np.array([[0, -0.4, -0.1], [0.4, 0, -0.2], [0.1, 0.2, 0]])
    hat[:3, 3] = twist[:3]
    np.testing.assert_allclose(derivative, pose @ hat, atol=1e-5)


def test_unknown_kinematics_is_rejected():
    with pytest.raises(ValueError, match="unknown kinematics 'tank'"):
        dof_mask("tank")


def flat_planes(scene):
    """The scene with each plane one flat colour of its own (plane k: blue k + 1 and green
    (k + 1) // 256; a flat texture warps to exactly its colour), so that a pixel names the
    plane it shows."""
    planes = [
        dataclasses.replace(
            plane, texture=np.full((512, 512, 3), [(k + 1) % 256, (k + 1) // 256, 200], np.uint8)
        )
        for k, plane in enumerate(scene.planes)
    ]
    return dataclasses.replace(scene, planes=planes, points=np.zeros((0, 3)), background=0)


def plane_codes(image):
    """The plane index each pixel of a flat_planes render shows (-1: the background)."""
    return image[..., 0].astype(int) + 256 * image[..., 1].astype(int) - 1


def test_the_renderer_draws_the_nearest_plane_as_the_ray_casting_does(monkeypatch, tmp_path):
    """On a cluttered generated scene (boxes standing on a large floor, several depths), every
    pixel away from a plane's edge shows the plane that truth.raycast finds nearest. Drawing by
    the planes' mean depth alone gets a share of them wrong (checked below), which is why the
    renderer has a depth test."""
    from qvs_nav.eval.generate import generate
    from qvs_nav.eval.scenarios import load_scenarios
    from qvs_nav.sim import renderer as renderer_module

    generated = generate("cluttered", 5)
    scene_file, scenarios_file = generated.write(tmp_path)
    scene = flat_planes(load_scene(str(scene_file)))
    scenario = next(iter(load_scenarios(scenarios_file).values()))
    camera = scene.camera
    u, v = np.meshgrid(np.arange(camera.width), np.arange(camera.height))
    pixels = np.column_stack([u.ravel(), v.ravel()]).astype(float)

    def nearest(pose):
        """The plane truth.raycast finds at each pixel, and the pixels away from edges: their
        13x13 neighbourhood sees one plane. Edges are anti-aliased over a texel of the mip level
        drawn, up to 6 px across on a face seen at a grazing angle (along its other axis: the
        level is chosen for the mean of the two)."""
        _, index = truth.raycast(scene, camera, pose, pixels)
        labels = (index.reshape(camera.shape) + 1).astype(np.float32)
        kernel = np.ones((13, 13), np.uint8)
        return labels - 1, cv2.dilate(labels, kernel) == cv2.erode(labels, kernel)

    poses = scenario.path[:: max(1, len(scenario.path) // 3)]
    truths = [nearest(pose) for pose in poses]
    renderer = Renderer(scene, color=True, blur_sigma=0.0)
    for pose, (index, inside) in zip(poses, truths):
        assert inside.sum() > 0.5 * camera.width * camera.height
        wrong = inside & (plane_codes(renderer.render(pose)) != index)
        assert not wrong.any(), np.argwhere(wrong)[:5]

    monkeypatch.setattr(renderer_module, "_in_front", lambda layer, alpha, drawn: alpha)
    by_order = Renderer(scene, color=True, blur_sigma=0.0)
    by_order = sum(
        int((inside & (plane_codes(by_order.render(pose)) != index)).sum())
        for pose, (index, inside) in zip(poses, truths)
    )
    assert by_order > 1000, by_order


def test_culling_the_planes_out_of_view_changes_no_pixel(tmp_path):
    """A generated cluttered scene's route, and poses around it: the renderer that draws only
    the planes its frustum test keeps (renderer._Culling) gives the image, pixel for pixel, of
    one that goes through every plane seen from its front, and the test keeps a minority."""
    from qvs_nav.eval.generate import generate
    from qvs_nav.eval.scenarios import load_scenarios

    scene_file, scenarios_file = generate("cluttered", 5).write(tmp_path)
    scene = load_scene(str(scene_file))
    scenario = next(iter(load_scenarios(scenarios_file).values()))
    rng = np.random.default_rng(3)
    poses = [
        pose @ pose_from_vector(np.concatenate([rng.normal(0, 0.1, 3), rng.normal(0, 0.3, 3)]))
        for pose in scenario.path
    ]
    culled, every = Renderer(scene), Renderer(scene)
    kept = []

    def keep(cull, R, t):
        shown = list(cull(R, t))
        kept.append(len(shown))
        return iter(shown)

    every._cull.bounds = np.array([[0.0, 0.0, 1.0]])  # the near plane only
    shown_by = culled._cull.candidates
    culled._cull.candidates = lambda R, t: keep(shown_by, R, t)
    for pose in poses:
        np.testing.assert_array_equal(culled.render(pose), every.render(pose))
    assert np.median(kept) < 0.5 * len(scene.planes)
