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


def _route(scene_name: str, trajectory: str) -> tuple:
    """(scene, teach trajectory): the named one, or the scene's first."""
    scene = load_scene(scene_path(scene_name))
    if not scene.trajectories:
        raise QvsNavError(f"scene {scene.name} ({scene.source}) defines no teach trajectory")
    name = trajectory or next(iter(scene.trajectories))
    if name not in scene.trajectories:
        raise QvsNavError(f"scene {scene.name} has no trajectory {name!r}; it has {', '.join(scene.trajectories)}")
    return scene, scene.trajectories[name]


def teach(scene_name: str, trajectory: str, out: Path, params: BuildParams, progress: bool = True):
    """Drive the simulated robot along a teach trajectory of the scene and build the memory in `out`.

    `params.verification` None takes the trajectory's."""
    scene, route = _route(scene_name, trajectory)
    params = replace(params, verification=params.verification or route.verification)
    renderer = Renderer(scene)
    poses = route.poses()
    frames = ((renderer.render(p), float(i), pose_to_vector(p)) for i, p in enumerate(poses))
    return build_memory_dir(out, tqdm(frames, total=len(poses), desc="teach", leave=False, disable=not progress),
                            scene.camera, params, progress_bars(progress))


def record_teach_bag(scene_name: str, trajectory: str, bag: Path, step: int = 5, rate: float = 10.0,
                     progress: bool = True) -> int:
    """The teach run as a video in a bag: the frames sim_camera_robot would publish while the robot
    moves along the trajectory, `step` of them from each memory image's pose to the next, `rate`
    frames per second of simulated time, with /clock, camera_info and the true pose. Every
    `step`-th frame is a memory image of the live teach: `memory build --bag --every-s step/rate`
    builds the same memory. Returns the frame count."""
    from rosgraph_msgs.msg import Clock

    from .bags import BagWriter, navigation_topics
    from .core.sim.trajectory import between
    from .nodes.convert import camera_info_message, image_message, pose_message, to_time

    scene, route = _route(scene_name, trajectory)
    taught = route.poses()
    poses = [taught[0]] + [b if j == step else between(a, b, j / step)
                           for a, b in zip(taught[:-1], taught[1:]) for j in range(1, step + 1)]
    topics = {t: navigation_topics()[t] for t in ("/clock", "/camera/image_raw", "/camera/camera_info",
                                                   "/ground_truth/pose")}
    writer = BagWriter(bag, topics, custom={"scene": scene.name, "trajectory": route.name, "spacing": route.spacing,
                                            "memory_every_s": step / rate,
                                            "made_by": f"qvs-nav teach --scene {scene_name} --bag {bag} --bag-step {step}"})
    renderer = Renderer(scene)
    try:
        for k, pose in enumerate(tqdm(poses, desc="teach bag", leave=False, disable=not progress)):
            t, time_ns = k / rate, int(round(k / rate * 1e9))
            writer.write("/clock", time_ns, Clock(clock=to_time(t)))
            writer.write("/camera/camera_info", time_ns, camera_info_message(scene.camera, t, "camera"))
            writer.write("/camera/image_raw", time_ns, image_message(renderer.render(pose), t, "camera"))
            writer.write("/ground_truth/pose", time_ns, pose_message(pose, t, "scene"))
    finally:
        writer.close()
    return len(poses)


def build_from_bag(bag: Path, topic: str, out: Path, camera, params: BuildParams, every_s: float = None,
                   every_m: float = None, every_px: float = None, progress: bool = True):
    """A memory from the images of a recorded teach run, subsampled by time (every_s), by the
    distance the recorded /ground_truth/pose travelled (every_m) or by image motion (every_px)."""
    from .bags import BagError, messages
    from .core.memory import keyframes
    from .nodes.convert import MessageError, from_time, image_array, pose_array

    wanted = {topic: "sensor_msgs/msg/Image", **({"/ground_truth/pose": "geometry_msgs/msg/PoseStamped"} if every_m else {})}
    records, _ = messages(bag, wanted)
    frames, poses = [], {}
    for name, _, msg in records:
        if name == topic:
            try:
                frames.append((image_array(msg), from_time(msg.header.stamp)))
            except MessageError as err:
                raise BagError(f"{bag}: {topic}: {err}") from None
        else:
            poses[from_time(msg.header.stamp)] = pose_array(msg.pose)
    if not frames:
        raise BagError(f"{bag}: no images on {topic}")
    if every_m:
        missing = [t for _, t in frames if t not in poses]
        if missing:
            raise BagError(f"{bag}: no /ground_truth/pose for the images stamped {missing[:3]}...")
        kept = keyframes.by_distance([poses[t] for _, t in frames], every_m)
    elif every_s:
        kept = keyframes.by_time([t for _, t in frames], every_s)
    else:
        kept = keyframes.by_appearance([image for image, _ in frames], every_px)
    chosen = ((frames[i][0], frames[i][1], pose_to_vector(poses[frames[i][1]]) if frames[i][1] in poses else None)
              for i in kept)
    return build_memory_dir(out, tqdm(chosen, total=len(kept), desc="bag", leave=False, disable=not progress),
                            camera, params, progress_bars(progress))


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
