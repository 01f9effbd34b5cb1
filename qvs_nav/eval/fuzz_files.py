"""The fuzzing properties of the file loaders: memory manifests and arrays, scene and
experiments files, bags (qvs_nav/eval/fuzz.py runs them)."""

import json
import shutil

import numpy as np
import yaml
from hypothesis import strategies as st

from qvs_nav.core.errors import QvsNavError
from qvs_nav.core.memory.store import MANIFEST, load_memory
from qvs_nav.eval import fuzz_inputs as inputs
from qvs_nav.eval.fuzz_inputs import Property
from qvs_nav.eval.scenarios import load_scenarios
from qvs_nav.resources import config_dir, scene_path
from qvs_nav.ros.bags import messages
from qvs_nav.sim.scene import load_scene

# -- files --------------------------------------------------------------------------------


def _manifest_cases(env):
    return inputs.mutations(json.loads((env.memory_root / MANIFEST).read_text()))


def _check_manifest(env, manifest) -> None:
    root = env.scratch / "memory"
    if not root.exists():
        shutil.copytree(env.memory_root, root)
    (root / MANIFEST).write_text(json.dumps(manifest, allow_nan=True))
    _loads_or_refuses(lambda: load_memory(root))


def _arrays_cases(env):
    names = ["features.npz", "index.npz", "graph.npz"]
    return st.tuples(
        st.sampled_from(names),
        st.sampled_from(["truncate", "bytes", "arrays"]),
        st.integers(0, 10**6),
        st.binary(max_size=64),
    )


def _check_arrays(env, case) -> None:
    name, how, where, junk = case
    root = env.scratch / "arrays"
    if root.exists():
        shutil.rmtree(root)
    shutil.copytree(env.memory_root, root)
    data = root / json.loads((root / MANIFEST).read_text())["data"] / name
    raw = data.read_bytes()
    if how == "truncate":
        data.write_bytes(raw[: where % max(1, len(raw))])
    elif how == "bytes":
        at = where % max(1, len(raw))
        data.write_bytes(raw[:at] + junk + raw[at + len(junk) :])
    else:
        with np.load(data, allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
        key = sorted(arrays)[where % len(arrays)]
        arrays[key] = (
            np.frombuffer(junk[: len(junk) // 4 * 4], np.int32) if junk else arrays[key][:0]
        )
        np.savez(data, **arrays)
    _loads_or_refuses(lambda: load_memory(root))


def _loads_or_refuses(load) -> None:
    """The loader returns, or raises its own error (a QvsNavError naming the file)."""
    try:
        load()
    except QvsNavError as err:
        assert str(err), "an error without a reason"


def _scene_cases(env):
    return inputs.mutations(yaml.safe_load(scene_path("planar").read_text()))


def _check_scene(env, data) -> None:
    path = env.scratch / "scene.yaml"
    path.write_text(yaml.safe_dump(data) if data is not None else "")
    _loads_or_refuses(lambda: load_scene(path))


def _scenarios_cases(env):
    return inputs.mutations(yaml.safe_load((config_dir() / "experiments.yaml").read_text()))


def _check_scenarios(env, data) -> None:
    path = env.scratch / "experiments.yaml"
    path.write_text(yaml.safe_dump(data) if data is not None else "")
    _loads_or_refuses(lambda: load_scenarios(path))


def _bag_cases(env):
    metadata = yaml.safe_load((env.teach_bag() / "metadata.yaml").read_text())
    return st.one_of(
        st.tuples(st.just("metadata"), inputs.mutations(metadata)),
        st.tuples(
            st.just("mcap"),
            st.tuples(st.integers(0, 2_000_000), st.binary(min_size=1, max_size=32)),
        ),
    )


def _check_bag(env, case) -> None:
    what, change = case
    bag = env.scratch / "bag"
    if bag.exists():
        shutil.rmtree(bag)
    shutil.copytree(env.teach_bag(), bag)
    if what == "metadata":
        (bag / "metadata.yaml").write_text(yaml.safe_dump(change))
    else:
        mcap = next(bag.glob("*.mcap"))
        raw = mcap.read_bytes()
        at, junk = change[0] % len(raw), change[1]
        mcap.write_bytes(raw[:at] + junk + raw[at + len(junk) :])
    _loads_or_refuses(lambda: messages(bag, {"/camera/image_raw": "sensor_msgs/msg/Image"}))


PROPERTIES = [
    Property("memory_manifest", _manifest_cases, _check_manifest),
    Property("memory_arrays", _arrays_cases, _check_arrays),
    Property("scene_file", _scene_cases, _check_scene),
    Property("experiments_file", _scenarios_cases, _check_scenarios),
    Property("bag", _bag_cases, _check_bag),
]
