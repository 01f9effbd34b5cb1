"""memory_server: loads a visual memory and tells the other nodes which one is in use.

The memory's on-disk format (core/memory/store.py) is the interface: the server validates a
memory, then publishes, latched, a summary naming its directory and data generation
(`memory/summary`, std_msgs/String, JSON); the planner loads that directory
read-only. The memory's descriptors and images do not travel over DDS (only the few images of a
plan's views, with the plan). Loading at run time goes through the
`load_memory` service (nav_msgs/srv/LoadMap, as Nav2's map_server loads maps): `map_url` is the
memory directory (or file://...), and the result codes say what was wrong. A memory that fails
to load never replaces the one in use.
"""

import json
import sys
from pathlib import Path
from urllib.parse import urlparse
from urllib.request import url2pathname

import numpy as np
from nav_msgs.srv import LoadMap
from std_msgs.msg import String

from qvs_nav.core.errors import MemoryFormatError, QvsNavError
from qvs_nav.core.memory.store import MANIFEST, load_memory
from qvs_nav.ros.common import LATCHED_QOS, QvsNode, run_node
from qvs_nav.ros.params import Param

ROLE = "loads a visual memory (parameter or load_memory service) and publishes which one is in use"
PARAMETERS = {
    "memory": Param(
        "",
        "memory directory loaded at start-up (empty: none until load_memory is called); "
        "at run time, call load_memory",
    ),
}
FAILED = LoadMap.Response.RESULT_UNDEFINED_FAILURE


def memory_location(location: str) -> Path:
    """The directory of a load_memory `map_url`: a path, or a file:// URL of this machine
    (percent escapes decoded); QvsNavError for a URL of another host or scheme."""
    if "://" not in location:
        return Path(location)
    try:
        url = urlparse(location)
    except ValueError as err:
        raise QvsNavError(f"{location!r}: not a URL ({err})") from None
    if url.scheme != "file":
        raise QvsNavError(f"{location!r}: only file:// URLs and paths name a memory")
    if url.netloc not in ("", "localhost"):
        raise QvsNavError(
            f"{location!r}: a memory on another host ({url.netloc}) cannot be loaded"
        )
    return Path(url2pathname(url.path))


def memory_summary(root: Path, memory) -> dict:
    """What memory/summary carries: where the memory is and what it holds."""
    sizes = (
        sorted(np.bincount(memory.graph.components()).tolist(), reverse=True)
        if len(memory)
        else []
    )
    return {
        "memory": str(root.resolve()),
        "data": memory.data_dir.name,
        "images": len(memory),
        "edges": len(memory.graph.links),
        "components": sizes,
        "verification": memory.verification,
    }


def result_code(err: MemoryFormatError) -> int:
    """LoadMap result for a memory that failed to load."""
    if Path(err.path).name == MANIFEST:
        missing = err.problem.startswith("missing")
        return (
            LoadMap.Response.RESULT_MAP_DOES_NOT_EXIST
            if missing
            else LoadMap.Response.RESULT_INVALID_MAP_METADATA
        )
    return LoadMap.Response.RESULT_INVALID_MAP_DATA


class MemoryServer(QvsNode):
    PARAMETERS = PARAMETERS

    def __init__(self, **kwargs):
        super().__init__("memory_server", **kwargs)
        self.memory = None
        self.summary_pub = self.create_publisher(String, "memory/summary", LATCHED_QOS)
        self.serve(LoadMap, "load_memory", self.on_load, failed=_failed)
        if self.p["memory"]:
            code = self.load(self.p["memory"])
            if code != LoadMap.Response.RESULT_SUCCESS:
                self.get_logger().error(f"no memory in use: {self.p['memory']} did not load")

    def load(self, location: str) -> int:
        try:
            root = memory_location(location)
        except QvsNavError as err:
            self.get_logger().error(f"memory not loaded, the previous one stays in use: {err}")
            return LoadMap.Response.RESULT_MAP_DOES_NOT_EXIST
        try:
            memory = load_memory(root)
        except MemoryFormatError as err:
            self.get_logger().error(f"memory not loaded, the previous one stays in use: {err}")
            return result_code(err)
        except OSError as err:
            self.get_logger().error(
                f"memory not loaded, the previous one stays in use: {root}: {err}"
            )
            return LoadMap.Response.RESULT_UNDEFINED_FAILURE
        self.memory = memory
        summary = memory_summary(root, memory)
        self.summary_pub.publish(String(data=json.dumps(summary)))
        self.get_logger().info(
            f"memory {summary['memory']}: {summary['images']} images, {summary['edges']} edges"
        )
        return LoadMap.Response.RESULT_SUCCESS

    def on_load(self, request, response):
        response.result = self.load(request.map_url)
        return response


def _failed(response):
    response.result = FAILED
    return response


def main(argv=None) -> int:
    return run_node("memory_server", ROLE, MemoryServer, argv)


if __name__ == "__main__":
    sys.exit(main())
