"""docs/results.md's generated-scene section and README's headline row, from benchmark rows."""

from qvs_nav.eval import report
from qvs_nav.eval.generalization import summarize


def _row(kind, success, failure="", false_done=False, ratio=0.8):
    return {
        "kind": kind,
        "method": "qualitative",
        "success": success,
        "failure": failure,
        "false_done": false_done,
        "path_ratio": ratio,
        "max_off_route": 0.1,
    }


def test_the_generated_scene_section_counts_what_the_benchmark_measured(tmp_path):
    rows = [
        _row("room", True),
        _row("room", False, "lost tracking"),
        _row("planar", False, "done away", false_done=True),
        _row("planar", True, ratio=0.6),
    ]
    result = {"scenes": 2, "runs": 2, "seed": 1000, "faults": "none", "measuring": True,
              "summary": summarize(rows), "methods": {"qualitative": summarize(rows)}}  # fmt: skip
    data = {"machine": report.machine(), "generalization": result}
    lines = report.write(data, tmp_path / "results.md")
    assert "## Generated scenes" in lines
    assert any("measuring seeds: no parameter was tuned on them" in line for line in lines)
    # qualitative | all | 4 runs | 50 % | ... | 1 false done | median path/route 0.70
    (everything,) = [line for line in lines if line.startswith("| qualitative | all |")]
    cells = [c.strip() for c in everything.strip("|").split("|")]
    assert cells[2:4] == ["4", "50 %"] and cells[-3:-1] == ["1", "0.70"]
    (room,) = [line for line in lines if line.startswith("| qualitative | room |")]
    assert "| 2 | 50 % | 1 |" in room  # its one failure: lost tracking, the first mode
    (headline,) = [r for r in report.headline(data) if "generated scenes" in r]
    assert "50 % reach the goal, 1 false done" in headline


def test_a_part_measured_at_another_commit_is_named_with_its_commit(tmp_path, monkeypatch):
    """`qvs-nav report --only generalization` reads the other parts from --work: results.md
    names the commit each of those was measured at, and only those."""
    rows = [_row("room", True)]
    result = {"scenes": 1, "runs": 1, "seed": 1000, "faults": "none", "measuring": True,
              "summary": summarize(rows), "methods": {"qualitative": summarize(rows)}}  # fmt: skip
    (tmp_path / "bench.json").write_text("{}")
    (tmp_path / "bench.measured").write_text("abc1234 2026-01-02")
    now = {**report.machine(), "commit": "def5678", "dirty": False}
    monkeypatch.setattr(report, "machine", lambda: now)
    monkeypatch.setattr("qvs_nav.eval.generalization.run_benchmark", lambda **kwargs: result)
    data = report.measure(tmp_path, 1, 1, 1, False, ["generalization"], echo=lambda *_: None)
    assert data["measured"] == {
        "generalization": "def5678 " + now["date"],
        "bench": "abc1234 2026-01-02",
    }
    lines = report.write(data, tmp_path / "results.md")
    (line,) = [x for x in lines if x.startswith("Measured at an earlier commit")]
    assert "bench at abc1234 2026-01-02" in line and "generalization" not in line


def test_the_benchmark_section_gives_the_tracker_ratio_accuracy_and_pipeline_per_scenario():
    bench = {
        "klt_300": {"median_ms": 2.0, "p95_ms": 2.5},
        "tracker_300": {
            "median_ms": 2.6,
            "p95_ms": 3.0,
            "over_klt_300": 1.3,
            "accuracy": {
                "planar": {
                    "median_px": 0.027,
                    "p95_px": 0.11,
                    "lost_in_view": 3,
                    "stayed_in_view": 173,
                }
            },
        },
        "frame_pipeline": {
            "median_ms": 7.0,
            "p95_ms": 16.0,
            "median_ms_by_scenario": {"exp1": 7.9, "exp4": 1.87},
        },
    }
    lines = report.bench_table(bench)
    assert "| tracker_300 | 2.600 | 3.000 |  |" in lines
    assert "| frame_pipeline | 7.000 | 16.000 | 1.0 |" in lines
    assert "- tracker_300 / klt_300 = 1.30 in this run (target 1.5)." in lines
    assert any(
        "planar scene" in line and "median 0.027 px" in line and "3 of the 173" in line
        for line in lines
    )
    assert "- frame_pipeline, median per scenario: exp1 7.900 ms, exp4 1.870 ms." in lines
