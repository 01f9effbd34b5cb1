"""Users' scenes and routes: collision bodies, routes with rounded corners, scenarios files
of one's own, and the generated scenes of the generalization benchmark."""

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from qvs_nav.core.errors import SceneFileError
from qvs_nav.core.geometry.pose import pose_from_vector
from qvs_nav.core.geometry.rotation import thetau_from_rotation
from qvs_nav.eval.generate import KINDS, generate, nearest_on_route
from qvs_nav.eval.scenarios import load_scenarios
from qvs_nav.sim.collision import Body, collision, distance_to_parallelogram
from qvs_nav.sim.scene import load_scene
from qvs_nav.sim.trajectory import TeachTrajectory

SQUARE = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])  # the unit square, z = 0


@settings(max_examples=60, deadline=None, derandomize=True)
@given(st.lists(st.floats(-3, 3), min_size=3, max_size=3), st.floats(0.2, 2), st.floats(-1, 1))
def test_distance_to_a_parallelogram_is_the_nearest_of_its_dense_samples(point, scale, shear):
    corners = SQUARE * [scale, 1, 1] + np.outer(SQUARE[:, 1], [shear, 0, 0])
    s, t = np.meshgrid(np.linspace(0, 1, 301), np.linspace(0, 1, 301))
    u, v = corners[1] - corners[0], corners[3] - corners[0]
    samples = corners[0] + s.reshape(-1, 1) * u + t.reshape(-1, 1) * v
    sampled = np.linalg.norm(samples - point, axis=1).min()
    exact = distance_to_parallelogram(np.array([point]), corners)[0]
    # the samples are 1/300 of a side apart: the nearest is within half a diagonal of a cell
    assert exact <= sampled + 1e-9
    assert sampled - exact <= 0.5 * np.hypot(*(np.abs(u) + np.abs(v))[:2]) / 300 + 1e-9


def test_a_camera_sphere_collides_nearer_than_its_radius_only():
    scene = load_scene(str(_write_box_scene()))
    body = Body.sphere(0.1)
    beside = pose_from_vector([0.5, 0.5, -0.11, 0, 0, 0])  # 11 cm in front of the face z = 0
    touching = pose_from_vector([0.5, 0.5, -0.09, 0, 0, 0])
    assert collision(scene, beside, body) is None
    assert collision(scene, touching, body) == "face"
    assert collision(scene, touching, None) is None  # no body: never checked


def test_a_base_reaches_below_its_camera_to_the_floor():
    """A base whose camera rides 0.3 m over the floor and reaches 0.27 m down clears it by
    3 cm; one reaching 0.32 m down hits it, although its camera is as high."""
    scene = load_scene(str(_write_box_scene()))
    level = pose_from_vector([3.0, 0.0, 3.0, 0, 0, 0])
    assert collision(scene, level, Body.base(0.15, below=0.27)) is None
    assert collision(scene, level, Body.base(0.15, below=0.32)) == "floor"


@pytest.mark.parametrize(
    "body", [Body.sphere(0.2), Body.base(0.15, below=0.6, above=0.1), Body.base(0.3, below=0.2)]
)
def test_a_body_comes_back_from_its_node_parameter(body):
    """The simulator node builds its body from [radius, below, above]: the same spheres."""
    again = Body.base(*body.parameter())
    assert again.radius == body.radius
    np.testing.assert_allclose(again.centres, body.centres, atol=1e-12)


def _write_box_scene(folder=None):
    import tempfile
    from pathlib import Path

    folder = Path(folder or tempfile.mkdtemp())
    scene = {
        "name": "box",
        "planes": [
            {"name": "face", "corners": SQUARE.tolist(), "texture": {"procedural": "blobs"}},
            {
                "name": "floor",
                "corners": [[-5, 0.3, 10], [10, 0.3, 10], [10, 0.3, -5], [-5, 0.3, -5]],
                "texture": {"procedural": "blobs"},
            },
        ],
    }
    (folder / "box.yaml").write_text(yaml.safe_dump(scene))
    return folder / "box.yaml"


def _heading_deg(pose) -> float:
    return float(np.degrees(thetau_from_rotation(pose[:3, :3])[1]))


def test_a_rounded_route_turns_while_it_moves_and_keeps_its_ends():
    """2 m forward, a turn of 90 deg on the spot, 1 m on: with radius 0.5 the turn is spread
    over the arc from 0.5 m before the corner to 0.5 m after it, which passes within
    0.25 m of the corner (a quadratic Bezier's middle is halfway to its control point:
    0.5 / sqrt(2) / 2 ... 0.18 m, checked against 0.25)."""
    waypoints = [
        pose_from_vector(v)
        for v in (
            [0, 0, 0, 0, 0, 0],
            [0, 0, 2, 0, 0, 0],
            [0, 0, 2, 0, np.pi / 2, 0],
            [1, 0, 2, 0, np.pi / 2, 0],
        )
    ]
    sharp = TeachTrajectory("t", waypoints, 0.2).poses()
    poses = TeachTrajectory("t", waypoints, 0.2, radius=0.5).poses()
    positions = np.array([p[:3, 3] for p in poses])
    headings = np.array([_heading_deg(p) for p in poses])
    np.testing.assert_allclose(poses[0], waypoints[0], atol=1e-12)
    np.testing.assert_allclose(poses[-1], waypoints[-1], atol=1e-12)
    steps = np.linalg.norm(np.diff(positions, axis=0), axis=1)
    assert steps.min() > 1e-6  # no turn on the spot left
    assert sum(np.linalg.norm(np.diff([p[:3, 3] for p in sharp], axis=0), axis=1) < 1e-9) == 8
    assert np.all(np.diff(headings) >= -1e-9) and headings[-1] == pytest.approx(90.0)
    turning = (headings > 1e-6) & (headings < 90 - 1e-6)
    along = positions[turning]
    assert np.all(along[:, 2] >= 1.5 - 1e-9) and np.all(along[:, 0] <= 0.5 + 1e-9)
    assert np.linalg.norm(positions - [0, 0, 2], axis=1).min() < 0.25
    # each image within the spacing of the last (a radian counting as a metre)
    turn = np.radians(np.abs(np.diff(headings)))
    assert np.all(steps + turn <= 0.2 + 1e-9)


def test_a_scenario_file_of_ones_own_names_its_scene_relative_to_itself(tmp_path):
    _write_box_scene(tmp_path)
    (tmp_path / "mine.yaml").write_text(
        yaml.safe_dump(
            {
                "along": {
                    "scene": "box.yaml",
                    "kinematics": "planar",
                    "start": [3.0, 0.0, 0.0, 0, 0, 0],
                    "route": {
                        "waypoints": [[3.0, 0, 0, 0, 0, 0], [3.0, 0, 1.0, 0, 0, 0]],
                        "spacing": 0.25,
                    },
                    "body": {"radius": 0.15, "below": 0.27},
                }
            }
        )
    )
    scenario = load_scenarios(tmp_path / "mine.yaml")["along"]
    assert scenario.scene == str((tmp_path / "box.yaml").resolve())
    assert scenario.routed and len(scenario.path) == 5
    np.testing.assert_allclose(scenario.path[-1][:3, 3], [3.0, 0, 1.0])
    assert scenario.body.radius == 0.15
    assert load_scene(scenario.scene).name == "box"


@pytest.mark.parametrize(
    "patch,field",
    [
        ({"body": {"sphere": -1}}, "along.body"),
        ({"body": {"radius": 0.1}}, "along.body"),
        ({"route": {"waypoints": [[0, 0, 0, 0, 0, 0]], "radius": 0}}, "along.route.radius"),
        ({"route": {"waypoints": [[0, 0, 0, 0, 0, 0]], "turns": 1}}, "along.route"),
        ({"route": "teach"}, "along.route"),
    ],
)
def test_a_bad_scenario_file_names_itself_and_the_field(tmp_path, patch, field):
    _write_box_scene(tmp_path)
    entry = {"scene": "box.yaml", "kinematics": "planar", "start": [0, 0, 0, 0, 0, 0]}
    entry.update({"path": [[0, 0, 1, 0, 0, 0]]} if "route" not in patch else {})
    (tmp_path / "mine.yaml").write_text(yaml.safe_dump({"along": {**entry, **patch}}))
    with pytest.raises(SceneFileError) as err:
        load_scenarios(tmp_path / "mine.yaml")
    assert "mine.yaml" in str(err.value) and field in str(err.value)


@pytest.mark.parametrize("kind", KINDS)
def test_a_generated_scene_is_the_same_for_a_seed_and_starts_off_its_route(kind, tmp_path):
    first, again, other = generate(kind, 7), generate(kind, 7), generate(kind, 8)
    assert first.scene == again.scene and first.scenarios == again.scenarios
    assert first.scene != other.scene
    scene_file, scenarios_file = first.write(tmp_path)
    scene = load_scene(str(scene_file))
    (scenario,) = load_scenarios(scenarios_file).values()
    assert scene.name == f"{kind}-7" and scenario.scene == str(scene_file.resolve())
    route = np.array([p[:3, 3] for p in scenario.path])
    length = np.linalg.norm(np.diff(route, axis=0), axis=1).sum()
    assert length == pytest.approx(first.route_length, rel=1e-6) and length > 1.0
    _, off = nearest_on_route(scenario.start[:3, 3], route)
    turned = np.degrees(np.linalg.norm(thetau_from_rotation(
        scenario.start[:3, :3].T @ scenario.path[0][:3, :3])))  # fmt: skip
    assert off[0] > 0.01 or turned > 0.5
    # the taught route never touches the scene: a run that collides is the method's failure
    assert all(collision(scene, p, scenario.body) is None for p in scenario.path)
    textures = [yaml.safe_dump(p["texture"]) for p in first.scene["planes"]]
    assert len(textures) > len(set(textures))  # a poster repeated (perceptual aliasing)


def test_every_done_away_from_the_goal_is_a_false_done_however_far():
    """The benchmark counts a false done for a `done` 3 cm away (over its 2 cm) and for one the
    campaign's coarser judgement already failed 1.4 m away; a failure that is not a done, or a
    done 1 cm away, is none."""
    from qvs_nav.eval.generalization import judged

    def row(success, failure, error, angle):
        return {"success": success, "failure": failure, "reason": "", "final_translation_error":
                error, "final_rotation_error_deg": angle}  # fmt: skip

    rows = [
        row(True, "", 0.01, 0.5),
        row(True, "", 0.03, 0.2),
        row(False, "done away", 1.4, 2.2),
        row(False, "stall", 0.2, 3.0),
    ]
    out = [judged(r) for r in rows]
    assert [r["false_done"] for r in out] == [False, True, True, False]
    assert [r["success"] for r in out] == [True, False, False, False]
    assert out[1]["failure"] == "done away"


def test_a_diffdrive_scenario_gives_its_bases_poses_and_the_camera_rides_on_its_mount():
    from qvs_nav.resources import config_dir

    scenario = load_scenarios(config_dir() / "experiments.yaml")["exp3-diffdrive"]
    # the base at (0, 0.3, -0.5) on the floor, facing +z: the camera 0.3 m up (y = 0), 0.2 m
    # ahead, its optical axis 0.1745 rad (10 deg) below the horizontal
    np.testing.assert_allclose(scenario.start[:3, 3], [0.0, 0.0, -0.3], atol=1e-12)
    np.testing.assert_allclose(scenario.start[:3, 2], [0.0, np.sin(0.1745), np.cos(0.1745)])
    assert len(scenario.path) == 7 and np.allclose([p[1, 3] for p in scenario.path], 0.0)
    np.testing.assert_allclose(scenario.base_T_camera[:3, 3], [0.2, 0.0, 0.3])


def test_a_mount_is_refused_for_a_robot_that_has_none_and_a_bad_one_named(tmp_path):
    base = "s:\n  scene: corridor\n  start: [0, 0, 0, 0, 0, 0]\n  path: [[0, 0, 1, 0, 0, 0]]\n"
    for extra, message in (
        ("  kinematics: planar\n  mount: [0, 0, 0, 0, 0, 0]\n", "only a diffdrive robot"),
        ("  kinematics: diffdrive\n  mount: [0, 0, 0.3]\n", "expected \\[x, y, z, roll"),
    ):
        path = tmp_path / "s.yaml"
        path.write_text(base + extra)
        with pytest.raises(SceneFileError, match=message) as err:
            load_scenarios(path)
        assert "s.mount" in str(err.value)
