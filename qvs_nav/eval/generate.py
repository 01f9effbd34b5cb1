"""Generated scenes with a taught route and a navigation scenario, for measuring how the method
does in places nobody tuned it on (`qvs-nav scene generate`, `qvs-nav benchmark
generalization`).

Four kinds, each drawn from a seed: `planar` (posters on one plane along a route with turns,
a camera on an arm over it), `corridor` (floor and walls, straight or with a 90 deg bend, a
mobile base), `room` (posters on three walls, a route turning 90 deg) and `cluttered` (boxes
taller than the camera at several depths along a route turning about 50 deg). Textures come
from a pool of every photograph scikit-image and matplotlib ship and procedural patterns of
several kinds and scales, low-texture and repetitive ones among them, and one poster is used
twice at two places of the route. The start is off the route. Scene frame: y down, the floor
(of the mobile kinds) at y = FLOOR_Y, the camera FLOOR_Y above it.
"""

from dataclasses import dataclass, field

import numpy as np
import yaml

from qvs_nav.core.geometry.pose import pose_from_vector
from qvs_nav.sim.textures import PHOTOGRAPHS, PROCEDURAL
from qvs_nav.sim.trajectory import TeachTrajectory

KINDS = ("planar", "corridor", "room", "cluttered")
FLOOR_Y = 0.3  # the floor's y; the mobile kinds' camera rides at y = 0
CAMERA = {"fx": 500.0, "fy": 500.0, "cx": 319.5, "cy": 239.5, "width": 640, "height": 480}
BASE = {"radius": 0.15, "below": 0.27, "above": 0.05}  # a mobile base under its camera
ARM = {"sphere": 0.08}
RADIUS = {"planar": 0.5, "arm6": 0.15}  # m cut from each corner of a route (a driven turn)
LOW_TEXTURE = ("gradient",)


@dataclass
class Generated:
    """A scene mapping (the schema of docs/simulator.md) and its scenarios mapping."""

    scene: dict
    scenarios: dict
    kind: str
    seed: int
    route_length: float = 0.0
    notes: list = field(default_factory=list)

    def write(self, out, scene_file: str = "scene.yaml") -> tuple:
        """scene.yaml and scenarios.yaml in the folder `out`; their paths."""
        from pathlib import Path

        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        scene_path, scenarios_path = out / scene_file, out / "scenarios.yaml"
        scene_path.write_text(_header(self) + yaml.safe_dump(self.scene, sort_keys=False))
        scenarios_path.write_text(_header(self) + yaml.safe_dump(self.scenarios, sort_keys=False))
        return scene_path, scenarios_path


def _header(g: Generated) -> str:
    return f"# made by `qvs-nav scene generate --kind {g.kind} --seed {g.seed}`\n"


class TexturePool:
    """Textures drawn without repeats until the pool is spent: photographs, procedural patterns
    of several kinds, seeds and sizes (a size is a scale: the same plane with a smaller texture
    shows coarser detail)."""

    def __init__(self, rng):
        self.rng = rng
        photos = [{"photo": name} for name in PHOTOGRAPHS]
        procedural = [
            {
                "procedural": kind,
                "seed": int(rng.integers(0, 10_000)),
                "size": int(rng.choice([256, 512, 1024])),
            }
            for kind in PROCEDURAL
            for _ in range(3)
        ]
        self.items = photos + procedural
        rng.shuffle(self.items)
        self.used = 0

    def next(self) -> dict:
        item = self.items[self.used % len(self.items)]
        self.used += 1
        return dict(item)

    def low_texture(self) -> dict:
        return {
            "procedural": str(self.rng.choice(LOW_TEXTURE)),
            "seed": int(self.rng.integers(0, 10_000)),
            "size": 256,
        }


def _rect(centre, u, v) -> list:
    """The corners of the parallelogram centre +- u/2 +- v/2 in texture order."""
    c, u, v = np.asarray(centre, float), 0.5 * np.asarray(u, float), 0.5 * np.asarray(v, float)
    return [_round(c - u - v), _round(c + u - v), _round(c + u + v), _round(c - u + v)]


def _round(p) -> list:
    return [round(float(x), 4) for x in p]


def _plane(name, corners, texture, two_sided=True) -> dict:
    out = {"name": name, "corners": corners, "texture": texture}
    if not two_sided:
        out["two_sided"] = False
    return out


def _pose(x, z, heading_deg, y=0.0) -> list:
    """A mobile camera at (x, y, z) looking along heading (0: +z, 90: +x), level."""
    return _round([x, y, z, 0.0, np.radians(heading_deg), 0.0])


def _route_length(poses: list) -> float:
    """The length of the path through the positions of 4x4 poses."""
    p = np.array([pose[:3, 3] for pose in poses])
    return float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))


def _scenario(
    scene_file, kinematics, waypoints, spacing, radius, start, body, verification, description
) -> dict:
    return {
        "description": description,
        "scene": scene_file,
        "kinematics": kinematics,
        "verification": verification,
        "route": {"waypoints": waypoints, "spacing": spacing, "radius": radius},
        "start": start,
        "body": body,
    }


# -- the kinds --------------------------------------------------------------------------------


def planar(seed: int, rng) -> Generated:
    """Posters on the plane z = 0 along a grid walk with two or three turns; an arm's camera
    0.8 m over it."""
    cell = 0.4
    steps = int(rng.integers(6, 9))
    pos, heading, cells, corners = np.zeros(2, int), np.array([1, 0]), [(0, 0)], [(0, 0)]
    turns = sorted(
        rng.choice(np.arange(2, steps - 1), size=int(rng.integers(2, 4)), replace=False)
    )
    for k in range(1, steps + 1):
        if k in turns:
            corners.append(tuple(pos))
            heading = np.array([-heading[1], heading[0]]) * int(rng.choice([-1, 1]))
        pos = pos + heading
        if tuple(pos) in cells:  # the walk never crosses itself: stop here
            pos = pos - heading
            break
        cells.append(tuple(pos))
    corners.append(tuple(pos))
    pool = TexturePool(rng)
    walk = list(cells)
    for cx, cy in walk:  # posters beside the walk too, some of them
        for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            if (cx + dx, cy + dy) not in cells and rng.random() < 0.3:
                cells.append((cx + dx, cy + dy))
    textures = [pool.next() for _ in cells]
    repeated = int(rng.integers(1, len(walk) - 1))  # one poster twice along the walk
    textures[len(walk) - 1 if repeated < len(walk) - 2 else 0] = dict(textures[repeated])
    textures[int(rng.integers(1, len(walk) - 1))] = pool.low_texture()
    planes = [
        _plane(f"poster{i}", _rect([cx * cell, cy * cell, 0.0], [cell, 0, 0], [0, cell, 0]), t)
        for i, ((cx, cy), t) in enumerate(zip(cells, textures))
    ]
    waypoints = [
        _round([cx * cell, cy * cell, -0.8, 0.0, 0.0, 0.0]) for cx, cy in dict.fromkeys(corners)
    ]
    start = list(waypoints[0])
    offset = rng.uniform(0.05, 0.1) * rng.choice([-1, 1], 2)
    start[0], start[1] = round(start[0] + offset[0], 4), round(start[1] + offset[1], 4)
    start[5] = round(float(np.radians(rng.uniform(-5, 5))), 4)
    start = _round(start)
    return _assemble(
        "planar",
        seed,
        planes,
        waypoints,
        0.25,
        start,
        "arm6",
        ARM,
        "homography",
        f"{len(cells)} posters on a plane, a route of {len(waypoints) - 2} turns",
    )


def corridor(seed: int, rng) -> Generated:
    """A corridor of walls 1 m high, straight or bent by 90 deg, its walls and floor textured in
    pieces of at most 2.5 m."""
    width = float(rng.uniform(1.2, 1.8))
    pool = TexturePool(rng)
    top, h = FLOOR_Y - 1.0, 0.5 * width
    if rng.random() < 0.5:
        length = float(rng.uniform(5.0, 7.5))
        walls = [
            ((-h, -0.5), (-h, length + 1.0)),
            ((h, -0.5), (h, length + 1.0)),
            ((-h, length + 1.0), (h, length + 1.0)),
        ]
        floors = [(-h, h, -0.5, length + 1.0)]
        waypoints = [_pose(0.0, 0.0, 0.0), _pose(0.0, length, 0.0)]
        shape = "straight"
    else:
        first, second = float(rng.uniform(3.5, 5.0)), float(rng.uniform(2.5, 4.0))
        s = float(rng.choice([-1.0, 1.0]))  # the bend: +1 towards +x, -1 towards -x
        far = s * (second + h + 1.0)
        walls = [
            ((-s * h, -0.5), (-s * h, first + h)),
            ((s * h, -0.5), (s * h, first - h)),
            ((-s * h, first + h), (far, first + h)),
            ((s * h, first - h), (far, first - h)),
            ((far, first - h), (far, first + h)),
        ]
        floors = [
            (-h, h, -0.5, first + h),
            (min(s * h, far), max(s * h, far), first - h, first + h),
        ]
        heading = 90.0 * s
        waypoints = [
            _pose(0.0, 0.0, 0.0),
            _pose(0.0, first, 0.0),
            _pose(0.0, first, heading),
            _pose(s * second, first, heading),
        ]
        shape = f"bent {'right' if s > 0 else 'left'}"
    planes = []
    route = np.array([[p[0], p[2]] for p in waypoints])
    for k, (a, b) in enumerate(walls):
        a, b = _read_from(np.array(a), np.array(b), route)
        for j, (p, q) in enumerate(_pieces(a, b, 2.5)):
            planes.append(_wall(f"wall{k}_{j}", p, q, top, pool.next()))
    for k, (x0, x1, z0, z1) in enumerate(floors):
        for j, (z_a, z_b) in enumerate(_spans(z0, z1, 2.5)):
            planes.append(_floor_rect(f"floor{k}_{j}", x0, x1, z_a, z_b, _floor_texture(rng)))
    _repeat_one(planes, lambda name: name.startswith("wall"), rng)
    start = _offset_start(waypoints[0], rng, 0.1)
    return _assemble(
        "corridor",
        seed,
        planes,
        waypoints,
        0.25,
        start,
        "planar",
        BASE,
        "fundamental",
        f"a corridor {width:.2f} m wide, {shape}",
    )


def room(seed: int, rng) -> Generated:
    """A room with posters on three walls; the route crosses it and turns 90 deg."""
    w, depth = float(rng.uniform(4.0, 6.0)), float(rng.uniform(4.5, 6.0))
    top = FLOOR_Y - 2.0
    pool = TexturePool(rng)
    corners = {  # each from its left end to its right end, as seen from inside
        "back": ([w / 2, -1.0], [-w / 2, -1.0]),
        "front": ([-w / 2, depth - 1.0], [w / 2, depth - 1.0]),
        "left": ([-w / 2, -1.0], [-w / 2, depth - 1.0]),
        "right": ([w / 2, depth - 1.0], [w / 2, -1.0]),
    }
    turn = int(rng.choice([-90, 90]))
    plain = "back"
    planes = []
    for name, (a, b) in corners.items():
        planes.append(_wall(name, np.array(a), np.array(b), top, pool.low_texture()))
        if name == plain:
            continue
        a, b = np.array(a), np.array(b)
        along = (b - a) / np.linalg.norm(b - a)
        inward = np.array([along[1], -along[0]])
        s, k = float(rng.uniform(0.15, 0.4)), 0
        while True:  # posters of several sizes, gaps of 0.1 to 0.4 m
            width, height = float(rng.uniform(0.6, 1.2)), float(rng.uniform(0.6, 1.1))
            if s + width > np.linalg.norm(b - a) - 0.15:
                break
            centre = a + along * (s + 0.5 * width) + inward * 0.01
            planes.append(
                _plane(
                    f"{name}_poster{k}",
                    _rect(
                        [centre[0], FLOOR_Y - float(rng.uniform(0.5, 0.8)), centre[1]],
                        [width * along[0], 0, width * along[1]],
                        [0, height, 0],
                    ),
                    pool.next(),
                )
            )
            s, k = s + width + float(rng.uniform(0.1, 0.4)), k + 1
    planes.append(_floor_rect("floor", -w / 2, w / 2, -1.0, depth - 1.0, _floor_texture(rng)))
    x0 = float(rng.uniform(-0.3, 0.3))
    forward = float(rng.uniform(1.5, 2.2))
    side = float(rng.uniform(1.0, 1.4))
    heading = float(turn)
    end_x = x0 + side * np.sin(np.radians(heading))
    waypoints = [
        _pose(x0, 0.0, 0.0),
        _pose(x0, forward, 0.0),
        _pose(x0, forward, heading),
        _pose(end_x, forward, heading),
    ]
    _repeat_one(planes, lambda name: "_poster" in name, rng)
    start = _offset_start(waypoints[0], rng, 0.1)
    return _assemble(
        "room",
        seed,
        planes,
        waypoints,
        0.2,
        start,
        "planar",
        BASE,
        "fundamental",
        f"a {w:.1f} x {depth:.1f} m room, posters on three walls, a 90 deg turn",
    )


def cluttered(seed: int, rng) -> Generated:
    """Boxes taller than the camera at several depths on both sides of a 2.5 m route that turns
    about 50 deg; a textured wall far behind them."""
    pool = TexturePool(rng)
    turn = float(rng.choice([-1, 1]) * rng.uniform(40, 60))
    first = float(rng.uniform(1.0, 1.4))
    second = 2.5 - first
    heading = np.radians(turn)
    corner = np.array([0.0, first])
    end = corner + second * np.array([np.sin(heading), np.cos(heading)])
    route = np.array([[0.0, 0.0], corner, end])
    planes = [_floor_rect("floor", -4.0, 4.0, -1.5, 5.5, _floor_texture(rng))]
    boxes = 0
    length = float(np.sum(np.linalg.norm(np.diff(route, axis=0), axis=1)))
    for s in np.arange(0.2, length + 1.5, 0.55):  # both sides of the route, and beyond its end
        point, normal = _along(route, s)
        for side in (-1.0, 1.0):
            if rng.random() > 0.75:
                continue
            size = rng.uniform(0.4, 0.8, 2)
            centre = point + side * normal * (
                0.5 + 0.5 * float(np.hypot(*size)) + float(rng.uniform(0.05, 0.8))
            )
            if nearest_on_route(centre, route)[1][0] < 0.5 + 0.5 * float(np.hypot(*size)):
                continue
            planes += _box(f"box{boxes}", centre, size, float(rng.uniform(1.2, 1.6)), pool)
            boxes += 1
    far = 5.5
    planes.append(
        _wall("far", np.array([-4.0, far]), np.array([4.0, far]), FLOOR_Y - 2.5, pool.next())
    )
    waypoints = [
        _pose(0.0, 0.0, 0.0),
        _pose(corner[0], corner[1], 0.0),
        _pose(corner[0], corner[1], turn),
        _pose(end[0], end[1], turn),
    ]
    _repeat_one(planes, lambda name: name.startswith("box") and "_top" not in name, rng)
    start = _offset_start(waypoints[0], rng, 0.08)
    return _assemble(
        "cluttered",
        seed,
        planes,
        waypoints,
        0.2,
        start,
        "planar",
        BASE,
        "fundamental",
        f"{boxes} boxes along a route turning {abs(turn):.0f} deg",
    )


GENERATORS = {"planar": planar, "corridor": corridor, "room": room, "cluttered": cluttered}


def generate(kind: str, seed: int) -> Generated:
    """The scene and scenarios of `kind` drawn from `seed` (the same seed, the same scene)."""
    if kind not in GENERATORS:
        raise KeyError(f"unknown kind {kind!r}; known: {', '.join(KINDS)}")
    return GENERATORS[kind](seed, np.random.default_rng([seed, KINDS.index(kind)]))


# -- pieces ------------------------------------------------------------------------------------


def _floor_texture(rng) -> dict:
    """A floor's: fine procedural blobs or noise (a photograph stretched over metres of floor
    would show no detail)."""
    return {
        "procedural": str(rng.choice(["blobs", "noise"])),
        "seed": int(rng.integers(0, 10_000)),
        "size": 1024,
    }


def _wall(name, a, b, top, texture) -> dict:
    """A vertical wall from the floor to y = top between (x, z) points a and b, its texture
    upright."""
    return _plane(
        name,
        [
            _round([a[0], top, a[1]]),
            _round([b[0], top, b[1]]),
            _round([b[0], FLOOR_Y, b[1]]),
            _round([a[0], FLOOR_Y, a[1]]),
        ],
        texture,
    )


def _read_from(a: np.ndarray, b: np.ndarray, route: np.ndarray) -> tuple:
    """The wall's ends (x, z) ordered left to right as seen from the nearest point of the route
    (so that its texture is not mirrored)."""
    middle = 0.5 * (a + b)
    d = middle - nearest_on_route(middle, route)[0][0]
    right = np.array([d[1], -d[0]])  # the viewer's right, looking along d with y down
    return (a, b) if (b - a) @ right >= 0 else (b, a)


def _floor_rect(name, x0, x1, z0, z1, texture) -> dict:
    """The floor over x in [x0, x1], z in [z0, z1]."""
    return _plane(
        name,
        [
            _round([x0, FLOOR_Y, z1]),
            _round([x1, FLOOR_Y, z1]),
            _round([x1, FLOOR_Y, z0]),
            _round([x0, FLOOR_Y, z0]),
        ],
        texture,
    )


def _spans(a: float, b: float, most: float) -> list:
    """[a, b] cut into equal spans of at most `most`."""
    count = max(1, int(np.ceil((b - a) / most - 1e-9)))
    edges = np.linspace(a, b, count + 1)
    return list(zip(edges[:-1], edges[1:]))


def _pieces(a: np.ndarray, b: np.ndarray, most: float) -> list:
    """The segment a-b cut into equal pieces of at most `most`."""
    return [
        (a + (b - a) * s / np.linalg.norm(b - a), a + (b - a) * t / np.linalg.norm(b - a))
        for s, t in _spans(0.0, float(np.linalg.norm(b - a)), most)
    ]


def _box(name, centre, size, height, pool) -> list:
    """A box standing on the floor: four one-sided sides facing out and its top."""
    (cx, cz), (sx, sz) = centre, size
    top = FLOOR_Y - height
    x0, x1, z0, z1 = cx - sx / 2, cx + sx / 2, cz - sz / 2, cz + sz / 2
    sides = {
        "s": ([x0, z0], [x1, z0]),
        "e": ([x1, z0], [x1, z1]),
        "n": ([x1, z1], [x0, z1]),
        "w": ([x0, z1], [x0, z0]),
    }
    faces = [
        _plane(
            f"{name}_{k}",
            _wall(k, np.array(a), np.array(b), top, None)["corners"],
            pool.next(),
            two_sided=False,
        )
        for k, (a, b) in sides.items()
    ]
    faces.append(
        _plane(
            f"{name}_top",
            [
                _round([x0, top, z1]),
                _round([x1, top, z1]),
                _round([x1, top, z0]),
                _round([x0, top, z0]),
            ],
            pool.low_texture(),
            two_sided=False,
        )
    )
    return faces


def _repeat_one(planes: list, candidate, rng, apart: float = 1.5) -> None:
    """One plane's texture given to another at least `apart` metres away (the same poster at
    two places: perceptual aliasing), both among the planes whose names `candidate` accepts."""
    chosen = [p for p in planes if candidate(p["name"])]
    centre = {id(p): np.mean(p["corners"], axis=0) for p in chosen}
    for k in rng.permutation(len(chosen)):
        far = [q for q in chosen if np.linalg.norm(centre[id(q)] - centre[id(chosen[k])]) >= apart]
        if far:
            far[int(rng.integers(len(far)))]["texture"] = dict(chosen[k]["texture"])
            return


def _along(route: np.ndarray, s: float) -> tuple:
    """The point at arc length s along the polyline (beyond its end: on its last segment's
    line) and the unit normal to the left of its direction there."""
    last = len(route) - 2
    for k in range(last + 1):
        a, e = route[k], route[k + 1] - route[k]
        step = float(np.linalg.norm(e))
        if s <= step or k == last:
            d = e / step
            return a + d * s, np.array([-d[1], d[0]])
        s -= step
    raise ValueError("a route of one point")


def nearest_on_route(points: np.ndarray, route: np.ndarray) -> tuple:
    """The nearest point (n, d) of the polyline through `route` (m, d) to each of `points`
    (n, d), and the distance (n,) to it."""
    points = np.atleast_2d(np.asarray(points, float))
    best, nearest = np.full(len(points), np.inf), np.zeros_like(points)
    for a, b in zip(route[:-1], route[1:]):
        e = b - a
        length2 = float(e @ e)
        s = np.zeros(len(points)) if length2 == 0 else np.clip((points - a) @ e / length2, 0, 1)
        foot = a + s[:, None] * e
        distance = np.linalg.norm(points - foot, axis=1)
        closer = distance < best
        best, nearest[closer] = np.where(closer, distance, best), foot[closer]
    return nearest, best


def _dedupe(poses: list) -> list:
    out = [poses[0]]
    for p in poses[1:]:
        if np.linalg.norm(np.array(p) - np.array(out[-1])) > 1e-6:
            out.append(p)
    return out


def _offset_start(pose: list, rng, lateral: float) -> list:
    """The route's first pose moved sideways by up to `lateral` m and turned by up to 5 deg."""
    heading = pose[4]
    side = rng.uniform(0.4, 1.0) * lateral * rng.choice([-1, 1])
    out = list(pose)
    out[0] = round(out[0] + side * np.cos(heading), 4)
    out[2] = round(out[2] - side * np.sin(heading), 4)
    out[4] = round(heading + float(np.radians(rng.uniform(-5, 5))), 4)
    return _round(out)


def _assemble(
    kind, seed, planes, waypoints, spacing, start, kinematics, body, verification, description
) -> Generated:
    """The scene and scenarios mappings; the route's corners rounded by RADIUS[kinematics]."""
    radius = RADIUS[kinematics]
    name = f"{kind}-{seed}"
    scene = {
        "name": name,
        "description": f"generated: {description}",
        "background": 30,
        "camera": dict(CAMERA),
        "planes": planes,
        "trajectories": {
            "teach": {
                "spacing": spacing,
                "radius": radius,
                "verification": verification,
                "waypoints": waypoints,
            }
        },
    }
    scenarios = {
        name: _scenario(
            "scene.yaml",
            kinematics,
            waypoints,
            spacing,
            radius,
            start,
            body,
            verification,
            description,
        )
    }
    taught = TeachTrajectory("route", [pose_from_vector(w) for w in waypoints], radius=radius)
    return Generated(scene, scenarios, kind, seed, _route_length(taught.poses()))
