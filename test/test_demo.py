"""`qvs-nav demo`: teach, then the five nodes as separate processes drive exp4 to the goal, and
the run is recorded into a bag that an independent MCAP reader decodes."""
from collections import Counter
from pathlib import Path

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from qvs_nav.demo import run_demo


def test_the_demo_reaches_the_goal_with_five_node_processes(tmp_path):
    outcome = run_demo("planar", "qualitative", tmp_path / "demo", timeout=300, progress=False)
    assert outcome["success"], outcome["status"]
    assert outcome["final_translation_error"] < 0.01 and outcome["final_rotation_error_deg"] < 1.0
    assert outcome["path"][0] == "view/start" and outcome["path"][-1] == "view/goal"
    assert outcome["exit_codes"] == {name: 0 for name in outcome["exit_codes"]} and len(outcome["exit_codes"]) == 5
    for name in outcome["exit_codes"]:
        assert (tmp_path / "demo" / "logs" / f"{name}.log").stat().st_size > 0

    (mcap_file,) = Path(outcome["bag"]).glob("*.mcap")
    with open(mcap_file, "rb") as f:
        decoded = Counter((channel.topic, type(msg).__name__) for _, channel, _, msg in make_reader(
            f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(topics=["/camera/image_raw", "/cmd_vel"]))
    # every command of the run is in the bag, and at least as many camera frames
    assert decoded[("/cmd_vel", "Twist")] >= outcome["iterations"] - 2
    assert decoded[("/camera/image_raw", "Image")] >= decoded[("/cmd_vel", "Twist")]
