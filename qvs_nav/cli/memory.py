"""`qvs-nav memory build`, `memory info`, `localize` and `plan`: the visual memory from the
command line, with progress bars on long work."""

import json
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from qvs_nav.cli.common import build_mapper, build_params, memory_build_arguments, print_memory
from qvs_nav.core.errors import QvsNavError
from qvs_nav.core.geometry.pose import pose_to_vector
from qvs_nav.core.memory import parallel
from qvs_nav.core.memory.build import BuildParams, build_memory_dir
from qvs_nav.core.memory.planning import localize, plan
from qvs_nav.core.memory.store import load_memory
from qvs_nav.eval.teach import progress_bars


def build_from_bag(
    bag: Path,
    topic: str,
    out: Path,
    camera,
    params: BuildParams,
    every_s: float = None,
    every_m: float = None,
    every_px: float = None,
    progress: bool = True,
    mapper=parallel.serial,
):
    """A memory from the images of a recorded teach run, subsampled by time (every_s), by the
    distance the recorded /ground_truth/pose travelled (every_m) or by image motion (every_px);
    its pairs verified by `mapper` (core/memory/parallel.py)."""
    from qvs_nav.core.memory import keyframes
    from qvs_nav.ros.bags import BagError, messages
    from qvs_nav.ros.convert import MessageError, from_time, image_array, pose_array

    wanted = {
        topic: "sensor_msgs/msg/Image",
        **({"/ground_truth/pose": "geometry_msgs/msg/PoseStamped"} if every_m else {}),
    }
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
    chosen = (
        (
            frames[i][0],
            frames[i][1],
            pose_to_vector(poses[frames[i][1]]) if frames[i][1] in poses else None,
        )
        for i in kept
    )
    return build_memory_dir(
        out,
        tqdm(chosen, total=len(kept), desc="bag", leave=False, disable=not progress),
        camera,
        params,
        progress_bars(progress),
        mapper,
    )


def read_image(path: Path) -> np.ndarray:
    image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if image is None:
        raise QvsNavError(f"{path}: missing or not an image file")
    return image


def build_from_images(
    folder: Path,
    out: Path,
    camera,
    params: BuildParams,
    period: float,
    progress: bool = True,
    mapper=parallel.serial,
):
    """A memory from the PNG/JPEG images of a folder in name order, stamped i * period seconds."""
    files = sorted(
        p for p in Path(folder).iterdir() if p.suffix.lower() in (".png", ".jpg", ".jpeg")
    )
    if not files:
        raise QvsNavError(f"{folder}: no .png or .jpg images")
    frames = ((read_image(f), i * period, None) for i, f in enumerate(files))
    return build_memory_dir(
        out,
        tqdm(frames, total=len(files), desc="images", leave=False, disable=not progress),
        camera,
        params,
        progress_bars(progress),
        mapper,
    )


def info(root: Path) -> dict:
    """Images, edges, connected components and sizes of a memory (the `memory info` JSON)."""
    memory = load_memory(root)
    labels = memory.graph.components()
    components = (
        [np.flatnonzero(labels == c).tolist() for c in range(labels.max() + 1)]
        if len(memory)
        else []
    )
    disk = sum(f.stat().st_size for f in Path(root).rglob("*") if f.is_file())
    return {
        "memory": str(root),
        "data": memory.data_dir.name,
        "verification": memory.verification,
        "features": int(len(memory.points)),
        "words": len(memory.vocabulary),
        "disk_bytes": disk,
        "images": [
            {
                "id": im.id,
                "stamp": im.stamp,
                "features": int(memory.offsets[im.id + 1] - memory.offsets[im.id]),
                **({"pose": im.pose} if im.pose is not None else {}),
            }
            for im in memory.images
        ],
        "edges": [
            {"a": edge.a, "b": edge.b, "weight": edge.weight, "matches": len(edge.in_a)}
            for edge in memory.graph.links
        ],
        "components": components,
    }


def info_text(summary: dict) -> str:
    sizes = sorted((len(c) for c in summary["components"]), reverse=True)
    return "\n".join(
        [
            (
                f"memory      {summary['memory']} ({summary['data']}, "
                f"{summary['disk_bytes'] / 1e6:.1f} MB on disk)"
            ),
            (
                f"images      {len(summary['images'])}, {summary['features']} features, "
                f"{summary['words']} visual words"
            ),
            f"edges       {len(summary['edges'])} (verification: {summary['verification']})",
            f"components  {len(sizes)} of sizes {sizes}",
        ]
    )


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


def add_parser(sub) -> None:
    memory = sub.add_parser("memory", help="build or inspect a visual memory")
    memory_sub = memory.add_subparsers(dest="memory_command", required=True)
    build = memory_sub.add_parser(
        "build", help="build a memory from a folder of images or a recorded teach run"
    )
    source = build.add_mutually_exclusive_group(required=True)
    source.add_argument("--images", type=Path, help="folder of .png/.jpg images (name order)")
    source.add_argument("--bag", type=Path, help="a recorded teach run (rosbag2 MCAP bag)")
    build.add_argument("--topic", default="/camera/image_raw", help="--bag: the image topic")
    build.add_argument("--every-s", type=float, help="--bag: keep a frame every this many seconds")
    build.add_argument(
        "--every-m", type=float, help="--bag: every this many metres of /ground_truth/pose travel"
    )
    build.add_argument(
        "--every-px", type=float, help="--bag: when the image has moved this many pixels (KLT)"
    )
    build.add_argument("--scene", default="planar", help="scene whose camera took the images")
    build.add_argument(
        "--period", type=float, default=1.0, help="seconds between images (their stamps)"
    )
    memory_build_arguments(build)
    build.set_defaults(run=run_build)
    info_parser = memory_sub.add_parser(
        "info", help="images, edges, connected components and sizes"
    )
    info_parser.add_argument("memory", type=Path)
    info_parser.add_argument(
        "--json", action="store_true", help="print JSON: images (id, pose), edges, components"
    )
    info_parser.set_defaults(run=run_info)

    loc = sub.add_parser(
        "localize", help="rank the memory images most similar to a view (no pose)"
    )
    loc.add_argument("--memory", type=Path, required=True)
    loc.add_argument("--image", type=Path, required=True)
    loc.add_argument("--k", type=int, default=5)
    loc.add_argument(
        "--json", action="store_true", help='print {"results": [{"id", "score", ...}]}, best first'
    )
    loc.set_defaults(run=run_localize)

    planner = sub.add_parser("plan", help="the image path between two views or memory images")
    planner.add_argument("--memory", type=Path, required=True)
    planner.add_argument("--start", required=True, help="image file or memory image id")
    planner.add_argument("--goal", required=True, help="image file or memory image id")
    planner.add_argument(
        "--k", type=int, default=5, help="memory images each new view is linked to (at most)"
    )
    planner.add_argument(
        "--json", action="store_true", help="print path, sets and each pair's geometry"
    )
    planner.set_defaults(run=run_plan)


def run_build(args) -> int:
    from dataclasses import replace

    from qvs_nav.resources import scene_path
    from qvs_nav.sim.scene import load_scene

    scene = load_scene(scene_path(args.scene))
    camera, params = scene.camera, build_params(args)
    if params.verification is None and scene.trajectories:  # the scene's model, as teach takes it
        params = replace(params, verification=next(iter(scene.trajectories.values())).verification)
    if args.bag and sum(v is not None for v in (args.every_s, args.every_m, args.every_px)) != 1:
        raise QvsNavError(
            "--bag needs one of --every-s, --every-m or --every-px (how frames are chosen)"
        )
    with build_mapper(args) as mapper:
        if args.bag:
            every = (args.every_s, args.every_m, args.every_px)
            build_from_bag(
                args.bag, args.topic, args.out, camera, params, *every, not args.quiet, mapper
            )
        else:
            build_from_images(
                args.images, args.out, camera, params, args.period, not args.quiet, mapper
            )
    return print_memory(args.out)


def run_info(args) -> int:
    summary = info(args.memory)
    print(json.dumps(summary, indent=1) if args.json else info_text(summary))
    return 0


def run_localize(args) -> int:
    result = localize_image(args.memory, args.image, args.k)
    if args.json:
        print(json.dumps(result, indent=1))
    else:
        for rank, r in enumerate(result["results"], 1):
            print(
                f"{rank}. memory image {r['id']:>5}  score {r['score']:.3f}  "
                f"(retrieval {r['retrieval_score']:.3f}, {r['verified_matches']} verified matches)"
            )
    return 0


def run_plan(args) -> int:
    result = plan_path(args.memory, args.start, args.goal, args.k)
    if args.json:
        print(json.dumps(result, indent=1))
    else:
        print("path  " + " -> ".join(str(v) for v in result["path"]))
        print("sets  " + " ".join(f"M_{i}:{n}" for i, n in enumerate(result["sets"])))
    return 0
