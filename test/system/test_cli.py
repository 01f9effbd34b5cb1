"""The qvs-nav subcommands, in process."""

import json

import cv2
import numpy as np
import pytest

from qvs_nav.cli import build_parser, main
from qvs_nav.core.geometry.pose import pose_from_vector, pose_to_vector
from qvs_nav.eval import bench
from qvs_nav.sim.renderer import Renderer


def test_render_writes_the_view_the_renderer_makes(tmp_path, scenes):
    out = tmp_path / "v.png"
    assert (
        main(
            [
                "render",
                "--scene",
                "object",
                "--pose",
                "0.1 -0.3 -0.9 0.2 0.1 0",
                "--out",
                str(out),
                "--gray",
            ]
        )
        == 0
    )
    expected = Renderer(scenes["object"]).render(
        pose_from_vector([0.1, -0.3, -0.9, 0.2, 0.1, 0.0])
    )
    np.testing.assert_array_equal(cv2.imread(str(out), cv2.IMREAD_UNCHANGED), expected)


def test_render_rejects_a_malformed_pose(capsys):
    with pytest.raises(SystemExit):
        main(["render", "--pose", "1 2 3"])
    assert "six numbers" in capsys.readouterr().err


def test_bench_writes_flat_json_with_median_and_p95(tmp_path, capsys):
    path = tmp_path / "bench.json"
    assert (
        main(
            [
                "bench",
                "--only",
                "transfer_500",
                "render_planar",
                "--repeat",
                "5",
                "--json",
                str(path),
            ]
        )
        == 0
    )
    data = json.loads(path.read_text())
    assert set(data) == {"transfer_500", "render_planar"}
    for entry in data.values():
        assert set(entry) == {"median_ms", "p95_ms"} and 0 < entry["median_ms"] <= entry["p95_ms"]
    table = capsys.readouterr().out
    assert "transfer_500" in table and "median ms" in table


def test_bench_names_are_the_documented_ones():
    assert {
        "render_object",
        "render_corridor",
        "render_planar",
        "klt_300",
        "transfer_500",
        "match_verify",
    } <= set(bench.BENCHMARKS)
    with pytest.raises(KeyError, match="unknown benchmarks"):
        bench.run(["nope"])


def test_selfcheck_writes_the_scenes_and_a_passing_report(tmp_path, capsys):
    assert main(["selfcheck", "--out", str(tmp_path)]) == 0
    assert {p.name for p in (tmp_path / "scenes").iterdir()} == {
        "object.png",
        "corridor.png",
        "planar.png",
    }
    report = json.loads((tmp_path / "selfcheck.json").read_text())
    assert len(report) == 5 and all(c["passed"] for c in report)


def test_experiment_writes_the_result_json_and_the_plot(tmp_path):
    out, plot = tmp_path / "r.json", tmp_path / "r.png"
    assert (
        main(
            [
                "experiment",
                "exp3",
                "--features",
                "ideal",
                "--json",
                str(out),
                "--plot",
                str(plot),
                "--quiet",
            ]
        )
        == 0
    )
    result = json.loads(out.read_text())
    for key in (
        "success",
        "iterations",
        "path_length",
        "final_translation_error",
        "final_rotation_error_deg",
        "min_visible_points",
        "interest_set_switches",
        "stalls",
        "method",
        "scenario",
        "trajectory",
    ):
        assert key in result
    assert result["success"] and result["scenario"] == "exp3" and result["method"] == "qualitative"
    assert len(result["trajectory"]) == result["iterations"] and len(result["trajectory"][0]) == 7
    assert plot.stat().st_size > 20_000


def test_experiment_runs_on_rendered_pixels_unless_told_otherwise():
    parser = build_parser()
    assert parser.parse_args(["experiment", "exp4"]).features == "tracked"
    assert parser.parse_args(["experiment", "exp4", "--features", "ideal"]).features == "ideal"


def test_experiment_rejects_unknown_parameters_and_scenarios(capsys):
    with pytest.raises(SystemExit):
        main(["experiment", "exp4", "--param", "speed=3"])
    assert "expected NAME=VALUE" in capsys.readouterr().err
    assert main(["experiment", "exp9", "--quiet"]) == 2
    assert "unknown scenario" in capsys.readouterr().err


@pytest.mark.parametrize("command", ["experiment", "campaign", "teach", "demo", "soak"])
def test_the_help_lists_the_scenarios_of_the_file_given(command, tmp_path, capsys):
    mine = tmp_path / "mine.yaml"
    pose = [0.0, 0.0, -0.8, 0.0, 0.0, 0.0]
    mine.write_text(
        json.dumps(
            {"my-walk": {"scene": "planar", "kinematics": "arm6", "start": pose, "path": [pose]}}
        )  # fmt: skip
    )
    for argv, listed in (([], False), (["--scenarios", str(mine)], True)):
        with pytest.raises(SystemExit):
            main([command, *argv, "--help"])
        out = " ".join(capsys.readouterr().out.split())
        assert "exp4-rotated" in out and ("my-walk" in out) is listed


# -- the visual memory commands -----------------------------------------------------------------


@pytest.fixture(scope="module")
def planar_memory(tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "mem"
    assert main(["teach", "--scene", "planar", "--out", str(out), "--quiet"]) == 0
    return out


def test_teach_then_memory_info_json_lists_images_with_poses_edges_and_components(
    planar_memory, scenes, capsys
):
    capsys.readouterr()
    assert main(["memory", "info", str(planar_memory), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    poses = scenes["planar"].trajectories["teach"].poses()
    assert [im["id"] for im in info["images"]] == list(range(len(poses)))
    np.testing.assert_allclose(
        [im["pose"] for im in info["images"]], [pose_to_vector(p) for p in poses], atol=1e-12
    )
    assert info["components"] == [list(range(len(poses)))]
    assert all(
        e["a"] < e["b"] and e["matches"] >= 30 and e["weight"] >= 1.0 for e in info["edges"]
    )


def test_localize_json_ranks_the_memory_image_of_the_same_view_first(
    planar_memory, scenes, tmp_path, capsys
):
    pose = scenes["planar"].trajectories["teach"].poses()[4]
    image = tmp_path / "q.png"
    cv2.imwrite(str(image), Renderer(scenes["planar"]).render(pose, gain=1.1))
    capsys.readouterr()
    assert (
        main(
            [
                "localize",
                "--memory",
                str(planar_memory),
                "--image",
                str(image),
                "--k",
                "3",
                "--json",
            ]
        )
        == 0
    )
    results = json.loads(capsys.readouterr().out)["results"]
    assert len(results) == 3 and results[0]["id"] == 4
    assert [r["score"] for r in results] == sorted((r["score"] for r in results), reverse=True)
    assert "pose" not in results[0]  # qualitative: no pose


def test_plan_json_between_ids_gives_the_path_and_set_sizes(planar_memory, capsys):
    capsys.readouterr()
    last = len(json.loads((planar_memory / "memory.json").read_text())["images"]) - 1
    assert (
        main(
            ["plan", "--memory", str(planar_memory), "--start", "0", "--goal", str(last), "--json"]
        )
        == 0
    )
    result = json.loads(capsys.readouterr().out)
    assert result["path"][0] == 0 and result["path"][-1] == last
    assert len(result["sets"]) == len(result["path"]) - 1 and min(result["sets"]) >= 30
    assert all(g["planar"] and len(g["homography"]) == 3 for g in result["geometry"])


def test_plan_from_a_view_of_nothing_says_which_end_and_exits_2(planar_memory, tmp_path, capsys):
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((480, 640), 30, np.uint8))
    assert (
        main(["plan", "--memory", str(planar_memory), "--start", str(blank), "--goal", "3"]) == 2
    )
    err = capsys.readouterr().err
    assert "the start view cannot be localized" in err and "Traceback" not in err


def test_commands_on_a_folder_that_is_not_a_memory_name_the_manifest(tmp_path, capsys):
    assert main(["memory", "info", str(tmp_path)]) == 2
    assert f"{tmp_path / 'memory.json'}: missing" in capsys.readouterr().err


def test_memory_build_from_a_folder_of_images_equals_teaching(
    planar_memory, scenes, tmp_path, capsys
):
    renderer = Renderer(scenes["planar"])
    folder = tmp_path / "images"
    folder.mkdir()
    for i, pose in enumerate(scenes["planar"].trajectories["teach"].poses()):
        cv2.imwrite(str(folder / f"{i:04d}.png"), renderer.render(pose))
    out = tmp_path / "built"
    assert (
        main(
            [
                "memory",
                "build",
                "--images",
                str(folder),
                "--out",
                str(out),
                "--verification",
                "homography",
                "--quiet",
            ]
        )
        == 0
    )
    capsys.readouterr()
    main(["memory", "info", str(out), "--json"])
    built = json.loads(capsys.readouterr().out)
    main(["memory", "info", str(planar_memory), "--json"])
    taught = json.loads(capsys.readouterr().out)
    assert built["edges"] == taught["edges"] and built["features"] == taught["features"]


def test_experiment_on_a_planned_path_keeps_the_papers_exp4_ranking(planar_memory, tmp_path):
    """exp4 on the path the memory plans: the qualitative law's path is the shortest of the
    three."""
    out = tmp_path / "r.json"
    assert (
        main(
            [
                "experiment",
                "exp4",
                "--memory",
                str(planar_memory),
                "--features",
                "ideal",
                "--method",
                "qualitative",
                "ibvs-each",
                "ibvs-skip",
                "--quiet",
                "--json",
                str(out),
            ]
        )
        == 0
    )
    runs = {r["method"]: r for r in json.loads(out.read_text())["runs"]}
    assert all(r["success"] for r in runs.values())
    assert (
        runs["qualitative"]["path_length"]
        < runs["ibvs-skip"]["path_length"]
        < runs["ibvs-each"]["path_length"]
    )
    assert len(runs["qualitative"]["path_poses"]) >= 4  # start, memory images, goal


def test_an_interrupted_campaign_keeps_the_rows_of_its_finished_runs(
    tmp_path, monkeypatch, capsys
):
    """Each run's row is a line of <json>.rows.jsonl as the run ends; the file goes once the
    JSON is written. Runs are replaced by rows made from their index (the run is not the point)."""
    from qvs_nav.eval import campaign_runner as campaign_command

    def fake_run(job):
        index = job[6]
        if index == 2:
            raise KeyboardInterrupt
        return {
            "run": index,
            "success": index == 0,
            "failure": "" if index == 0 else "stall",
            "reason": "r",
        }

    monkeypatch.setattr(campaign_command, "one_run", fake_run)
    out = tmp_path / "c.json"
    (tmp_path / "c.json.rows.jsonl").write_text(
        '{"run": 9, "stale": true}\n'
    )  # an earlier campaign's
    with pytest.raises(KeyboardInterrupt):
        main(
            [
                "campaign",
                "--scenario",
                "exp4",
                "--runs",
                "3",
                "--jobs",
                "1",
                "--quiet",
                "--json",
                str(out),
            ]
        )
    lines = [
        json.loads(line) for line in (tmp_path / "c.json.rows.jsonl").read_text().splitlines()
    ]
    assert [(r["scenario"], r["run"], r["success"]) for r in lines] == [
        ("exp4", 0, True),
        ("exp4", 1, False),
    ]
    assert not out.exists()


def test_frame_pipeline_is_the_observation_less_tracking_and_waiting_plus_the_step():
    """bench._Pipeline on an episode whose calls each advance a fake clock by a known time:
    observe() 5 ms, of which its prepare_next() 1 ms and the tracker 2 ms, then the step 0.5 ms:
    every frame's pipeline is 5 - 1 - 2 + 0.5 = 2.5 ms."""
    from types import SimpleNamespace

    now = [0.0]

    def spend(ms):
        now[0] += ms / 1e3

    tracker = SimpleNamespace(track=lambda image: spend(2.0))
    observer = SimpleNamespace(tracker=tracker, prepare_next=lambda: spend(1.0))

    def observe(image):
        observer.prepare_next()
        observer.tracker.track(image)
        spend(2.0)

    observer.observe = observe
    episode = SimpleNamespace(
        route=SimpleNamespace(tracked=observer),
        navigator=SimpleNamespace(step=lambda obs, t: spend(0.5)),
    )
    pipeline = bench._Pipeline(episode, lambda: now[0])
    for k in range(4):
        observer.observe(None)
        episode.navigator.step(None, k)
    np.testing.assert_allclose(pipeline.frames_ms(), [2.5] * 4)
