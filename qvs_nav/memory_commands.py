"""`qvs-nav teach`, `memory build`, `memory info`, `localize` and `plan`: the visual memory from
the command line, with progress bars on long work."""
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from .core.errors import QvsNavError
from .core.memory.build import BuildParams, build_memory_dir
from .core.memory.planning import localize, plan
from .core.memory.store import load_memory
from .core.pose import pose_to_vector
from .core.sim.renderer import Renderer
from .core.sim.scene import load_scene
from .resources import scene_path


def progress_bars(enabled: bool):
    """The `progress` callable of build_memory: a tqdm bar per stage (its desc given by the stage)."""
    return lambda iterable, **kw: tqdm(iterable, leave=False, disable=not enabled, mininterval=0.5, **kw)


def teach(scene_name: str, trajectory: str, out: Path, params: BuildParams, progress: bool = True):
    """Drive the simulated robot along a teach trajectory of the scene and build the memory in `out`.

    `params.verification` None takes the trajectory's."""
    scene = load_scene(scene_path(scene_name))
    if not scene.trajectories:
        raise QvsNavError(f"scene {scene.name} ({scene.source}) defines no teach trajectory")
    name = trajectory or next(iter(scene.trajectories))
    if name not in scene.trajectories:
        raise QvsNavError(f"scene {scene.name} has no trajectory {name!r}; it has {', '.join(scene.trajectories)}")
    route = scene.trajectories[name]
    params = replace(params, verification=params.verification or route.verification)
    renderer = Renderer(scene)
    poses = route.poses()
    frames = ((renderer.render(p), float(i), pose_to_vector(p)) for i, p in enumerate(poses))
    return build_memory_dir(out, tqdm(frames, total=len(poses), desc="teach", leave=False, disable=not progress),
                            scene.camera, params, progress_bars(progress))


def read_image(path: Path) -> np.ndarray:
    image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if image is None:
        raise QvsNavError(f"{path}: missing or not an image file")
    return image


def build_from_images(folder: Path, out: Path, camera, params: BuildParams, period: float, progress: bool = True):
    """A memory from the PNG/JPEG images of a folder in name order, stamped i * period seconds."""
    files = sorted(p for p in Path(folder).iterdir() if p.suffix.lower() in (".png", ".jpg", ".jpeg"))
    if not files:
        raise QvsNavError(f"{folder}: no .png or .jpg images")
    frames = ((read_image(f), i * period, None) for i, f in enumerate(files))
    return build_memory_dir(out, tqdm(frames, total=len(files), desc="images", leave=False, disable=not progress),
                            camera, params, progress_bars(progress))


def info(root: Path) -> dict:
    """Images, edges, connected components and sizes of a memory (the `memory info` JSON)."""
    memory = load_memory(root)
    labels = memory.graph.components()
    components = [np.flatnonzero(labels == c).tolist() for c in range(labels.max() + 1)] if len(memory) else []
    disk = sum(f.stat().st_size for f in Path(root).rglob("*") if f.is_file())
    return {
        "memory": str(root), "data": memory.data_dir.name, "verification": memory.verification,
        "features": int(len(memory.points)), "words": len(memory.vocabulary), "disk_bytes": disk,
        "images": [{"id": im.id, "stamp": im.stamp, "features": int(memory.offsets[im.id + 1] - memory.offsets[im.id]),
                    **({"pose": im.pose} if im.pose is not None else {})} for im in memory.images],
        "edges": [{"a": l.a, "b": l.b, "weight": l.weight, "matches": len(l.in_a)} for l in memory.graph.links],
        "components": components,
    }


def info_text(summary: dict) -> str:
    sizes = sorted((len(c) for c in summary["components"]), reverse=True)
    return "\n".join([
        f"memory      {summary['memory']} ({summary['data']}, {summary['disk_bytes'] / 1e6:.1f} MB on disk)",
        f"images      {len(summary['images'])}, {summary['features']} features, {summary['words']} visual words",
        f"edges       {len(summary['edges'])} (verification: {summary['verification']})",
        f"components  {len(sizes)} of sizes {sizes}",
    ])


def _end(memory, text: str):
    """A path end given as a memory image id or an image file."""
    if text.isdigit():
        return int(text)
    return read_image(Path(text))


def localize_image(root: Path, image: Path, k: int) -> dict:
    return {"results": localize(load_memory(root), read_image(image), k).results()}


def plan_path(root: Path, start: str, goal: str, k: int) -> dict:
    memory = load_memory(root)
    return plan(memory, _end(memory, start), _end(memory, goal), k).summary()
