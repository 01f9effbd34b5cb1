"""memory_server over DDS on simulated time: the load_memory service's result codes, and a bad
memory never replaces the good one."""

import json

from nav_msgs.srv import LoadMap
from ros_harness import Harness, parameters
from std_msgs.msg import String

from qvs_nav.ros.common import LATCHED_QOS
from qvs_nav.ros.memory_server import MemoryServer


def _call(h, client, url):
    future = client.call_async(LoadMap.Request(map_url=url))
    assert h.spin_until(future.done)
    return future.result().result


def test_load_memory_codes_and_the_latched_summary(context, planar_memory, tmp_path):
    good_memory, poses = planar_memory
    server = MemoryServer(context=context, parameter_overrides=parameters())
    h = Harness(context, [server])
    client = h.client.create_client(LoadMap, "load_memory")
    assert client.wait_for_service(timeout_sec=10)
    assert h.on_clock(server)

    assert (
        _call(h, client, str(tmp_path / "nowhere")) == LoadMap.Response.RESULT_MAP_DOES_NOT_EXIST
    )
    assert _call(h, client, f"file://{good_memory}") == LoadMap.Response.RESULT_SUCCESS
    # a late subscriber still gets the summary (transient local)
    summaries = []
    h.client.create_subscription(
        String, "memory/summary", lambda m: summaries.append(json.loads(m.data)), LATCHED_QOS
    )
    assert h.spin_until(lambda: summaries, 10)
    assert summaries[-1]["images"] == len(poses) and summaries[-1]["memory"] == str(
        good_memory.resolve()
    )

    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "memory.json").write_text(
        json.dumps({"format": "qvs_nav visual memory", "version": 99})
    )
    assert _call(h, client, str(broken)) == LoadMap.Response.RESULT_INVALID_MAP_METADATA
    manifest = json.loads((good_memory / "memory.json").read_text())
    corrupt = tmp_path / "corrupt"
    (corrupt / manifest["data"]).mkdir(parents=True)
    (corrupt / "memory.json").write_text(json.dumps(manifest))
    (corrupt / manifest["data"] / "features.npz").write_bytes(b"PK\x03\x04 not a zip")
    assert _call(h, client, str(corrupt)) == LoadMap.Response.RESULT_INVALID_MAP_DATA
    # the good memory is still the one in use, and the summary still names it
    assert server.memory is not None and len(server.memory) == len(poses)
    count = len(summaries)
    h.advance(0.2)
    assert len(summaries) == count and summaries[-1]["memory"] == str(good_memory.resolve())
    h.close()
