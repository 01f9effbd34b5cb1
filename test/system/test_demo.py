"""`qvs-nav demo`: teach, then the five nodes as separate processes drive exp4 to the goal, and
the run is recorded into a bag that an independent MCAP reader decodes and that replays to the
same commands, to the last bit, on the machine that recorded it."""

import os
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from qvs_nav.eval.demo import iterations, run_demo
from qvs_nav.eval.scenarios import pick
from qvs_nav.eval.soak import latency_thirds
from qvs_nav.ros.replay import replay


@pytest.mark.parametrize("name", ["exp4", "exp3-diffdrive"])
def test_the_demo_reaches_the_goal_with_five_node_processes(tmp_path, name, monkeypatch):
    """The arm, and the differential-drive base whose cmd_vel is (v, omega) in base_link. Each
    demo in a ROS domain of its own: the goal image the one before published latched from this
    process could otherwise still be in the graph."""
    domain = int(os.environ["ROS_DOMAIN_ID"])
    monkeypatch.setenv(
        "ROS_DOMAIN_ID", str((domain + {"exp4": 45, "exp3-diffdrive": 90}[name]) % 100)
    )
    outcome = run_demo(pick(name), "qualitative", tmp_path / "demo", timeout=300, progress=False)
    assert outcome["success"], outcome["status"]
    assert outcome["final_translation_error"] < 0.01 and outcome["final_rotation_error_deg"] < 1.0
    assert outcome["path"][0] == "view/start" and outcome["path"][-1] == "view/goal"
    assert (
        outcome["exit_codes"] == {name: 0 for name in outcome["exit_codes"]}
        and len(outcome["exit_codes"]) == 5
    )
    for name in outcome["exit_codes"]:
        assert (tmp_path / "demo" / "logs" / f"{name}.log").stat().st_size > 0

    (mcap_file,) = Path(outcome["bag"]).glob("*.mcap")
    with open(mcap_file, "rb") as f:
        decoded = Counter(
            (channel.topic, type(msg).__name__)
            for _, channel, _, msg in make_reader(
                f, decoder_factories=[DecoderFactory()]
            ).iter_decoded_messages(topics=["/camera/image_raw", "/cmd_vel"])
        )
        f.seek(0)
        commands = [
            msg
            for _, _, _, msg in make_reader(
                f, decoder_factories=[DecoderFactory()]
            ).iter_decoded_messages(topics=["/cmd_vel"])
        ]
    if name == "exp3-diffdrive":  # only the base's forward speed and turn rate
        assert all(m.linear.y == m.linear.z == m.angular.x == m.angular.y == 0.0 for m in commands)
        assert any(m.linear.x > 0 for m in commands) and any(m.angular.z for m in commands)
    # every command of the run is in the bag (reliable), and a camera frame for each but one:
    # the recorder takes the camera best effort, as the nodes do, and may miss a frame under load
    assert decoded[("/cmd_vel", "Twist")] >= outcome["iterations"] - 2
    assert decoded[("/camera/image_raw", "Image")] >= decoded[("/cmd_vel", "Twist")] - 1
    # the nodes are deterministic: the tracker and the controller in this process, fed the
    # recorded frames, command what the live processes did (replay's tolerance: 1e-9)
    replayed = replay(Path(outcome["bag"]), check=True, progress=False)
    assert replayed.first_divergence is None, replayed.divergence
    assert replayed.commands >= outcome["iterations"] - 2


def test_a_runs_iterations_are_its_commands_up_to_its_end():
    """The statuses after the first terminal one (the controller answers every later frame with
    `done`) and the `waiting` of each new path are not iterations; a re-plan's are."""
    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

    states = [
        "waiting",
        "qualitative",
        "qualitative",
        "replanning",
        "waiting",
        "qualitative",
        "final",
        "done",
        "done",
        "done",
    ]
    status = [DiagnosticStatus(values=[KeyValue(key="state", value=s)]) for s in states]
    assert iterations(status) == 6
    assert iterations(status[:3]) == 2  # a run cut short: every command so far
    assert iterations([]) == 0


def _processes_mentioning(text: str) -> list:
    found = []
    for entry in Path("/proc").iterdir():
        try:
            if entry.name.isdigit() and text.encode() in (entry / "cmdline").read_bytes():
                found.append(entry.name)
        except OSError:
            continue
    return found


def test_sigterm_to_a_command_running_nodes_stops_its_nodes(tmp_path, planar_memory):
    """`kill` (SIGTERM) of `qvs-nav soak` stops the five node process groups it started, as
    Ctrl-C does, instead of leaving them running (they are in sessions of their own)."""
    import shutil
    import signal
    import subprocess
    import sys
    import time

    shutil.copytree(planar_memory[0], tmp_path / "live_memory")
    soak = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "qvs_nav",
            "soak",
            "--minutes",
            "5",
            "--faults",
            "none",
            "--cache",
            str(tmp_path),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    marker = str(
        tmp_path / "live_memory"
    )  # the memory_server's parameter; the others: by their log dir
    end = time.monotonic() + 60
    while not _processes_mentioning(marker) and time.monotonic() < end:
        time.sleep(0.5)
    nodes = _processes_mentioning(marker)
    assert nodes, "the nodes never started"
    time.sleep(2.0)
    soak.send_signal(signal.SIGTERM)
    assert soak.wait(timeout=60) == 128 + signal.SIGTERM
    assert not any(Path(f"/proc/{pid}").exists() for pid in nodes)


def test_the_soaks_latency_growth_compares_thirds_of_its_full_minutes():
    """Minutes 1-29 of a 30-minute soak rising by 1 ms a minute: thirds 1-10, 11-20, 21-29, their
    medians 5.5, 15.5 and 25 ms. The start-up minute and the last partial one (minute 30) are
    left out however far off they are; a flat soak with one minute's peak grows by nothing."""
    rising = {m: float(m) for m in range(31)} | {0: 90.0, 30: 90.0}
    assert latency_thirds(rising, 30) == [5.5, 15.5, 25.0]
    flat = {m: 20.0 for m in range(31)} | {17: 34.0, 30: 26.0}
    assert latency_thirds(flat, 30) == [20.0, 20.0, 20.0]
    assert latency_thirds({0: 20.0, 1: 20.0, 2: 20.0, 3: 20.0}, 3) == []  # minutes 1-2: too few


def test_the_live_bench_splits_latency_at_the_points_and_counts_frames_without_command():
    """Images at 0.1 s steps; frame 0.2 got no command (dropped), frame 0.3's points were not
    seen (in the latencies, not in the split); the frame after the leg's last command is not
    counted."""
    from types import SimpleNamespace

    from qvs_nav.eval import live_bench

    image_wall = {0.0: 10.0, 0.1: 10.1, 0.2: 10.2, 0.3: 10.3, 0.4: 10.4}
    points_wall = {0.0: 10.006, 0.1: 10.108, 0.2: 10.207}
    commands = [(0.0, 10.009), (0.1, 10.112), (0.3, 10.311)]
    probe = SimpleNamespace(image_wall=image_wall, points_wall=points_wall, commands=commands)
    latencies, dropped, parts = live_bench._latencies(probe, [(0, 3)])
    np.testing.assert_allclose(latencies, [9.0, 12.0, 11.0], atol=1e-6)
    np.testing.assert_allclose(parts, [[6.0, 3.0], [8.0, 4.0]], atol=1e-6)
    assert dropped == 1


def test_the_live_bench_counts_a_stop_it_resumes_from_and_ends_on_a_long_one_or_a_loss(
    monkeypatch, tmp_path
):
    """A watchdog stop ends when tracked points come again: the live loop counts it and goes on;
    a stop longer than STOPPED_FOR, or a terminal state (lost, stalled), ends the run."""
    from types import SimpleNamespace

    from qvs_nav.core.errors import QvsNavError
    from qvs_nav.eval import live_bench

    clock = {"now": 0.0}
    monkeypatch.setattr(live_bench.time, "perf_counter", lambda: clock["now"])
    probe = SimpleNamespace(current="qualitative", status=[SimpleNamespace(message="why")])
    probe.state = lambda: probe.current
    stops = {"count": 0, "since": None}

    def at(t, state):
        clock["now"], probe.current = t, state
        live_bench._watch_stops(probe, stops, tmp_path)

    limit = live_bench.STOPPED_FOR
    for t, state in [
        (0.0, "qualitative"),
        (1.0, "stopped"),
        (1.5, "stopped"),
        (3.0, "qualitative"),
        (4.0, "stopped"),
        (4.0 + limit - 0.1, "stopped"),
        (4.0 + limit, "final"),
    ]:
        at(t, state)
    assert stops["count"] == 2 and stops["since"] is None
    at(30.0, "stopped")
    with pytest.raises(QvsNavError, match=f"stopped for {limit:.0f} s: why"):
        at(30.0 + limit + 0.1, "stopped")
    for state in ("lost", "stalled"):
        with pytest.raises(QvsNavError, match=f"ended {state}: why"):
            at(60.0, state)
