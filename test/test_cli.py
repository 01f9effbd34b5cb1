"""The qvs-nav subcommands, in process."""
import json

import cv2
import numpy as np
import pytest

from qvs_nav import bench
from qvs_nav.cli import main
from qvs_nav.core.pose import pose_from_vector
from qvs_nav.core.sim.renderer import Renderer


def test_render_writes_the_view_the_renderer_makes(tmp_path, scenes):
    out = tmp_path / "v.png"
    assert main(["render", "--scene", "object", "--pose", "0.1 -0.3 -0.9 0.2 0.1 0", "--out", str(out), "--gray"]) == 0
    expected = Renderer(scenes["object"]).render(pose_from_vector([0.1, -0.3, -0.9, 0.2, 0.1, 0.0]))
    np.testing.assert_array_equal(cv2.imread(str(out), cv2.IMREAD_UNCHANGED), expected)


def test_render_rejects_a_malformed_pose(capsys):
    with pytest.raises(SystemExit):
        main(["render", "--pose", "1 2 3"])
    assert "six numbers" in capsys.readouterr().err


def test_bench_writes_flat_json_with_median_and_p95(tmp_path, capsys):
    path = tmp_path / "bench.json"
    assert main(["bench", "--only", "transfer_500", "render_planar", "--repeat", "5", "--json", str(path)]) == 0
    data = json.loads(path.read_text())
    assert set(data) == {"transfer_500", "render_planar"}
    for entry in data.values():
        assert set(entry) == {"median_ms", "p95_ms"} and 0 < entry["median_ms"] <= entry["p95_ms"]
    table = capsys.readouterr().out
    assert "transfer_500" in table and "median ms" in table


def test_bench_names_are_the_documented_ones():
    assert {"render_object", "render_corridor", "render_planar", "klt_300", "transfer_500", "match_verify"} <= set(bench.BENCHMARKS)
    with pytest.raises(KeyError, match="unknown benchmarks"):
        bench.run(["nope"])


def test_selfcheck_writes_the_scenes_and_a_passing_report(tmp_path, capsys):
    assert main(["selfcheck", "--out", str(tmp_path)]) == 0
    assert {p.name for p in (tmp_path / "scenes").iterdir()} == {"object.png", "corridor.png", "planar.png"}
    report = json.loads((tmp_path / "selfcheck.json").read_text())
    assert len(report) == 5 and all(c["passed"] for c in report)


def test_experiment_writes_the_result_json_and_the_plot(tmp_path):
    out, plot = tmp_path / "r.json", tmp_path / "r.png"
    assert main(["experiment", "exp3", "--json", str(out), "--plot", str(plot), "--quiet"]) == 0
    result = json.loads(out.read_text())
    for key in ("success", "iterations", "path_length", "final_translation_error", "final_rotation_error_deg",
                "min_visible_points", "interest_set_switches", "stalls", "method", "scenario", "trajectory"):
        assert key in result
    assert result["success"] and result["scenario"] == "exp3" and result["method"] == "qualitative"
    assert len(result["trajectory"]) == result["iterations"] and len(result["trajectory"][0]) == 7
    assert plot.stat().st_size > 20_000


def test_experiment_rejects_unknown_parameters_and_scenarios(capsys):
    with pytest.raises(SystemExit):
        main(["experiment", "exp4", "--param", "speed=3"])
    assert "expected NAME=VALUE" in capsys.readouterr().err
    assert main(["experiment", "exp9", "--quiet"]) == 2
    assert "unknown scenario" in capsys.readouterr().err
