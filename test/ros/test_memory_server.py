"""memory_server over DDS on simulated time: the load_memory service's result codes, and a bad
memory never replaces the good one."""

import json
import shutil
from pathlib import Path

import pytest
from nav_msgs.srv import LoadMap
from ros_harness import Harness, parameters
from std_msgs.msg import String

from qvs_nav.core.errors import QvsNavError
from qvs_nav.ros.common import LATCHED_QOS
from qvs_nav.ros.memory_server import MemoryServer, memory_location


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

    # a manifest whose stamp is not a number, and a URL of another host: refused, memory kept
    odd = tmp_path / "odd stamp"
    shutil.copytree(good_memory, odd)
    manifest = json.loads((odd / "memory.json").read_text())
    manifest["images"][0]["stamp"] = "x"
    (odd / "memory.json").write_text(json.dumps(manifest))
    assert _call(h, client, str(odd)) == LoadMap.Response.RESULT_INVALID_MAP_METADATA
    assert (
        _call(h, client, f"file://robot2{good_memory}")
        == LoadMap.Response.RESULT_MAP_DOES_NOT_EXIST
    )
    assert server.memory is not None and len(server.memory) == len(poses)
    # percent escapes in a file:// URL are decoded (the space of "odd stamp", once repaired)
    manifest["images"][0]["stamp"] = 0.0
    (odd / "memory.json").write_text(json.dumps(manifest))
    url = "file://localhost" + str(odd).replace(" ", "%20")
    assert _call(h, client, url) == LoadMap.Response.RESULT_SUCCESS
    assert h.spin_until(lambda: summaries[-1]["memory"] == str(odd.resolve()), 10)
    h.close()


def test_memory_locations_from_paths_and_file_urls():
    assert memory_location("/data/mem") == Path("/data/mem")
    assert memory_location("relative/mem") == Path("relative/mem")
    assert memory_location("file:///data/my%20mem") == Path("/data/my mem")
    assert memory_location("file://localhost/data/mem") == Path("/data/mem")
    for url in ("file://other/data/mem", "http://host/mem", "file://[::1"):
        with pytest.raises(QvsNavError):
            memory_location(url)
