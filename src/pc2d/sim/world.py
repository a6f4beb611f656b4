"""A procedural street world: a curved centre line, its cross-section (road, parking, curbs, sidewalks, verges,
lots), cross streets, buildings, boundaries, vegetation, street furniture, parked and moving road users.

Everything is laid out in street coordinates (``s`` along the centre line, ``d`` to its left) and turned into
world triangles through ``CentreLine``. Moving road users stay separate (``Mover``): they are posed per scan.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pc2d.sim import objects
from pc2d.sim.classes import COLOURS, ID, REFLECTIVITY
from pc2d.sim.config import StyleConfig
from pc2d.sim.meshes import Mesh, box, concat, grid_strip, make, pose, quad

DS = 1.0  # station spacing of the centre line (m)


@dataclass
class CentreLine:
    """A centre line sampled every ``DS`` metres: stations, positions, headings, elevation, straightness."""

    s: np.ndarray  # (M,)
    xy: np.ndarray  # (M, 2)
    heading: np.ndarray  # (M,) unwrapped
    z: np.ndarray  # (M,) elevation of the street (m)
    straight: np.ndarray  # (M,) bool

    @property
    def length(self) -> float:
        return float(self.s[-1])

    def frame(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions (n, 2) and headings (n,) at stations ``s`` (linear interpolation)."""
        s = np.atleast_1d(np.asarray(s, float))
        xy = np.stack([np.interp(s, self.s, self.xy[:, 0]), np.interp(s, self.s, self.xy[:, 1])], 1)
        return xy, np.interp(s, self.s, self.heading)

    def elevation(self, s: np.ndarray) -> np.ndarray:
        return np.interp(s, self.s, self.z)

    def point(self, s: np.ndarray, d: np.ndarray) -> np.ndarray:
        """World xy (n, 2) of street coordinates (s, d)."""
        xy, h = self.frame(s)
        return xy + np.asarray(d, float)[..., None] * np.stack([-np.sin(h), np.cos(h)], -1)

    def place(self, s: float, d: float, z: float = 0.0, yaw: float = 0.0) -> np.ndarray:
        """4x4 pose of an object at (s, d), ``z`` above the street, pitched with it, turned by ``yaw``."""
        xy = self.point(np.array([s]), np.array([d]))[0]
        slope = float(self.elevation(s + 0.5) - self.elevation(s - 0.5))  # over 1 m
        street = pose(xy[0], xy[1], float(self.elevation(s)) + z, float(self.frame(np.array([s]))[1][0]),
                      pitch=float(np.arctan(slope)))
        return street @ pose(0.0, 0.0, yaw=yaw)


def make_centre_line(length: float, style: StyleConfig, rng: np.random.Generator) -> CentreLine:
    """A centre line of straight pieces and arcs (radius 60-200 m) covering ``length`` metres, over gentle hills."""
    curvature: list[np.ndarray] = []
    total = 0
    n_target = int(np.ceil(length / DS)) + 1
    while total < n_target:
        if rng.random() < style.curve_prob:
            radius, angle = rng.uniform(60, 200), np.deg2rad(rng.uniform(15, 60))
            n = max(int(radius * angle / DS), 1)
            curvature.append(np.full(n, rng.choice([-1, 1]) / radius))
        else:
            curvature.append(np.zeros(max(int(rng.uniform(40, 150) / DS), 1)))
        total += len(curvature[-1])
    k = np.concatenate(curvature)[:n_target]
    heading = np.concatenate([[0.0], np.cumsum(k[:-1] * DS)])
    xy = np.concatenate([[[0.0, 0.0]], np.cumsum(np.stack([np.cos(heading[:-1]), np.sin(heading[:-1])], 1) * DS, 0)])
    s = np.arange(n_target) * DS
    wavelength, phase = rng.uniform(150, 400, 2), rng.uniform(0, 2 * np.pi, 2)
    z = style.hill_amplitude * (np.sin(2 * np.pi * s[:, None] / wavelength + phase) - np.sin(phase)).sum(1) / 2
    return CentreLine(s, xy, heading, z, k == 0)


@dataclass
class Mover:
    """A road user that moves: its local mesh and a trajectory along the street at constant speed."""

    mesh: Mesh
    s0: float
    d: float
    speed: float  # m/s along +s (negative: against the street direction)

    def pose(self, path: CentreLine, t: float) -> np.ndarray:
        s = float(np.clip(self.s0 + self.speed * t, 0, path.length))
        return path.place(s, self.d, yaw=0.0 if self.speed >= 0 else np.pi)


@dataclass
class Street:
    """The cross-section of one street (same on the whole sequence), per side where it differs."""

    half: float  # half carriageway width
    lanes: int
    parking: tuple[float, float]  # parking lane width right (-d) and left (+d), 0 = none
    sidewalk: float
    curb: float
    verge: float
    ground: int  # verge and yard class (grass or soil)

    def curb_d(self, side: int) -> float:
        return self.half + self.parking[0 if side < 0 else 1]

    def lot_d(self, side: int) -> float:
        """Distance of the property line from the centre line."""
        return self.curb_d(side) + self.sidewalk + self.verge

    def lane_centres(self) -> np.ndarray:
        w = 2 * self.half / self.lanes
        return -self.half + (np.arange(self.lanes) + 0.5) * w


@dataclass
class World:
    """A sequence's world: the static mesh, the movers, the street and the ego trajectory parameters."""

    path: CentreLine
    street: Street
    static: Mesh
    movers: list[Mover]
    ego_s0: float
    ego_speed: float
    ego_d: float
    intersections: list[float] = field(default_factory=list)
    sun: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))  # unit vector toward the sun

    def ego_pose(self, t: float) -> np.ndarray:
        """Vehicle pose (ground below the vehicle origin, x forward) at time ``t``; gentle lane keeping sway."""
        s = self.ego_s0 + self.ego_speed * t
        sway = 0.15 * np.sin(0.3 * s)
        slope = 0.15 * 0.3 * np.cos(0.3 * s)
        return self.path.place(s, self.ego_d + sway, yaw=float(np.arctan(slope)))

    def dynamic(self, t: float, centre: np.ndarray, radius: float) -> Mesh:
        """The movers posed at time ``t``, keeping those within ``radius`` of ``centre`` (xy)."""
        posed = [m.mesh.transform(m.pose(self.path, t)) for m in self.movers]
        return concat([m for m in posed if np.linalg.norm(m.vertices[:, :2].mean(0) - centre[:2]) < radius])


def _u(rng: np.random.Generator, r: list[float]) -> float:
    return float(rng.uniform(r[0], r[1]))


def _holes(intervals: list[tuple[float, float]], holes: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """The parts of ``intervals`` outside every hole."""
    out = []
    for a, b in intervals:
        parts = [(a, b)]
        for h0, h1 in holes:
            parts = [p for q in parts for p in ((q[0], min(q[1], h0)), (max(q[0], h1), q[1])) if p[1] - p[0] > 1e-6]
        out += parts
    return out


def _stations(s0: float, s1: float) -> np.ndarray:
    return np.unique(np.concatenate([np.arange(s0, s1, DS), [s1]]))


def strip(path: CentreLine, s0: float, s1: float, d0: float, d1: float, z0: float, z1: float, cls: int, **kw) -> Mesh:
    """A ribbon along the street from (d0, z0) to (d1, z1) above the street, over stations s0..s1."""
    s = _stations(s0, s1)
    a = np.column_stack([path.point(s, np.full(len(s), d0)), path.elevation(s) + z0])
    b = np.column_stack([path.point(s, np.full(len(s), d1)), path.elevation(s) + z1])
    return grid_strip(a, b, cls, **kw)


_LAND_BANDS = np.array([0.0, 1.0, 3.0, 6.0, 10.0, 15.0, 22.0, 30.0, 40.0, 55.0, 80.0])


def land(path: CentreLine, s0: float, s1: float, d0: float, side: int, z: float, roughness: float, phases: np.ndarray,
         cls: int, **kw) -> Mesh:
    """Verge and yards from ``d0`` outward on one side: bands of ground, bumpy away from the sidewalk edge."""
    s = _stations(s0, s1)
    bands = []
    for d in d0 + _LAND_BANDS:
        xy = path.point(s, np.full(len(s), side * d))
        ramp = min((d - d0) / 3.0, 1.0)
        bump = np.sin(xy[:, 0] / 7.3 + phases[0]) * np.sin(xy[:, 1] / 5.1 + phases[1])
        bands.append(np.column_stack([xy, path.elevation(s) + z + roughness * ramp * bump]))
    return concat([grid_strip(a, b, cls, **kw) for a, b in zip(bands[:-1], bands[1:])])


def _cls_look(cls: str) -> dict:
    return {"reflectivity": float(REFLECTIVITY[ID[cls]]), "colour": COLOURS[ID[cls]]}


def _weighted(rng: np.random.Generator, mix: dict[str, float]) -> str:
    names = list(mix)
    p = np.array([mix[n] for n in names], float)
    return names[rng.choice(len(names), p=p / p.sum())]


class _Builder:
    """Accumulates the meshes of one world; keeps the instance counter and the random generator."""

    def __init__(self, path: CentreLine, street: Street, style: StyleConfig, rng: np.random.Generator):
        self.path, self.street, self.style, self.rng = path, street, style, rng
        self.parts: list[Mesh] = []
        self.movers: list[Mover] = []
        self.next_instance = 1
        self.phases = rng.uniform(0, 2 * np.pi, 2)  # of the terrain bumps
        self.parked: dict[int, list[tuple[float, float]]] = {-1: [], 1: []}  # taken parking slots per side

    def free(self, side: int, a: float, c: float) -> bool:
        """Whether the stretch ``[a, c]`` of the ``side`` parking lane holds no parked vehicle yet."""
        return all(c <= a0 or a >= c0 for a0, c0 in self.parked[side])

    def take(self, side: int, a: float, c: float) -> bool:
        """Reserve the stretch ``[a, c]`` of the ``side`` parking lane for a vehicle; False if it is taken."""
        if not self.free(side, a, c):
            return False
        self.parked[side].append((a, c))
        return True

    def instance(self) -> int:
        self.next_instance += 1
        return self.next_instance - 1

    def put(self, mesh: Mesh, s: float, d: float, yaw: float = 0.0, z: float = 0.0) -> None:
        self.parts.append(mesh.transform(self.path.place(s, d, z, yaw)))

    def scale(self) -> float:
        return _u(self.rng, self.style.object_scale)

    def road_user(self, kind: str, instance: int) -> Mesh:
        """A vehicle, two-wheeler or rider mesh of ``kind`` (a world class name)."""
        rng, sc = self.rng, self.scale()
        builders = {
            "car": lambda: objects.car(rng, instance, sc),
            "truck": lambda: objects.truck(rng, instance, sc),
            "bus": lambda: objects.bus(rng, instance, sc),
            "other_vehicle": lambda: objects.other_vehicle(rng, instance, sc),
            "motorcycle": lambda: objects.two_wheeler(rng, instance, True, "motorcycle"),
            "bicycle": lambda: objects.two_wheeler(rng, instance, False, "bicycle"),
            "bicyclist": lambda: objects.rider(rng, instance, motor=False),
            "motorcyclist": lambda: objects.rider(rng, instance, motor=True),
            "pedestrian": lambda: objects.person(rng, instance),
        }
        return builders[kind]()


def _ground(b: _Builder, cross: list[float], cross_w: float) -> None:
    """Road, lane markings, parking lanes, curbs, sidewalks, verges and yards along the whole street."""
    p, st, L = b.path, b.street, b.path.length
    full = [(0.0, L)]
    road = {"cls": ID["road"], **_cls_look("road")}
    b.parts.append(strip(p, 0, L, -st.half, st.half, 0, 0, **road))
    gaps = [(c - cross_w / 2, c + cross_w / 2) for c in cross]
    walk_gaps = [(c - cross_w / 2 - st.sidewalk, c + cross_w / 2 + st.sidewalk) for c in cross]
    mark = {"cls": ID["lane_marking"], **_cls_look("lane_marking")}
    for a, c in _holes(full, gaps):  # edge lines
        for side in (-1, 1):
            b.parts.append(strip(p, a, c, side * (st.half - 0.35), side * (st.half - 0.2), 0.01, 0.01, **mark))
    w = 2 * st.half / st.lanes
    for k in range(1, st.lanes):  # dashed lane dividers (solid centre line on 4+ lanes)
        d = -st.half + k * w
        solid = st.lanes >= 4 and k == st.lanes // 2
        dashes = full if solid else [(x, x + 3.0) for x in np.arange(0, L - 3, 9.0)]
        for a, c in _holes(dashes, gaps):
            b.parts.append(strip(p, a, c, d - 0.07, d + 0.07, 0.01, 0.01, **mark))
    for c in cross:  # zebra crossings before and after the junction
        for off in (-1, 1):
            s0 = c + off * (cross_w / 2 + 1.5)
            for d in np.arange(-st.half + 0.5, st.half - 0.5, 1.0):
                b.parts.append(strip(p, s0 - 1.5, s0 + 1.5, d, d + 0.5, 0.01, 0.01, **mark))
    for side in (-1, 1):
        e = st.curb_d(side)
        if e > st.half:
            b.parts.append(strip(p, 0, L, side * st.half, side * e, 0.002, 0.002, cls=ID["parking"],
                                 **_cls_look("parking")))
        curb = {"cls": ID["curb"], **_cls_look("curb")}
        for a, c in _holes(full, gaps):
            b.parts.append(strip(p, a, c, side * e, side * e, 0, st.curb, **curb))
        for a, c in _holes(full, walk_gaps):
            b.parts.append(strip(p, a, c, side * e, side * (e + st.sidewalk), st.curb, st.curb,
                                 cls=ID["sidewalk"], **_cls_look("sidewalk")))
            v = e + st.sidewalk
            b.parts.append(strip(p, a, c, side * v, side * v, st.curb, st.curb - 0.05, **curb))
            b.parts.append(land(p, a, c, v, side, st.curb - 0.05, b.style.terrain_roughness, b.phases,
                                cls=st.ground, **_cls_look("grass" if st.ground == ID["grass"] else "soil")))
    for c in cross:
        _cross_street(b, c, cross_w)


def _cross_street(b: _Builder, s: float, width: float) -> None:
    """A straight cross street at station ``s``: road, centre dashes, curbs and sidewalks, on both sides."""
    st = b.street
    T = b.path.place(s, 0.0)
    far = st.lot_d(1) + 80
    road, walk, curb = ({"cls": ID[n], **_cls_look(n)} for n in ("road", "sidewalk", "curb"))
    for side in (-1, 1):
        y0, y1 = side * st.half, side * far
        parts = [quad(np.array([[-width / 2, y0, 0], [width / 2, y0, 0], [width / 2, y1, 0], [-width / 2, y1, 0]]),
                      **road)]
        for x in np.arange(st.curb_d(side) + 3, far, 9.0):
            parts.append(box((0, side * x, 0.01), (0.14, 3.0, 0.001), ID["lane_marking"], **_cls_look("lane_marking")))
        for edge in (-1, 1):
            x0, x1 = edge * width / 2, edge * (width / 2 + st.sidewalk)
            ye = side * st.curb_d(side)
            parts.append(quad(np.array([[x0, ye, st.curb], [x1, ye, st.curb], [x1, y1, st.curb], [x0, y1, st.curb]]),
                              **walk))
            parts.append(quad(np.array([[x0, ye, 0], [x0, y1, 0], [x0, y1, st.curb], [x0, ye, st.curb]]), **curb))
        b.parts += [m.transform(T) for m in parts]


def _lots(b: _Builder, side: int, blocked: list[tuple[float, float]]) -> None:
    """Buildings, lot boundaries, yard vegetation and driveway cars along one side of the street."""
    st, sty, rng = b.street, b.style, b.rng
    lot = st.lot_d(side)
    s = 0.0
    while s < b.path.length:
        w = _u(rng, sty.lot_width)
        a, c = s, min(s + w, b.path.length)
        s = c
        if any(a < h1 and c > h0 for h0, h1 in blocked):
            continue
        setback = _u(rng, sty.setback)
        mid = (a + c) / 2
        r = rng.random()
        line = side * lot
        if r < sty.fence_prob:
            b.parts.append(strip(b.path, a, c, line, line, -0.3, rng.uniform(1.0, 1.8), cls=ID["fence"],
                                 **_cls_look("fence")))
        elif r < sty.fence_prob + sty.wall_prob:
            h = rng.uniform(0.8, 2.5)
            look = {"cls": ID["wall"], **_cls_look("wall")}
            b.parts += [strip(b.path, a, c, line, line, -0.3, h, **look),
                        strip(b.path, a, c, line, line + side * 0.3, h, h, **look),
                        strip(b.path, a, c, line + side * 0.3, line + side * 0.3, -0.3, h, **look)]
        elif r < sty.fence_prob + sty.wall_prob + sty.hedge_prob:
            _hedge(b, a, c, line + side * 0.5)
        if rng.random() < sty.building_prob:
            _building(b, mid, side * (lot + setback), (c - a) * rng.uniform(0.6, 0.95), side)
        for _ in range(rng.poisson(sty.yard_trees)):
            b.put(objects.tree(rng, 0, b.scale()), rng.uniform(a, c), side * (lot + rng.uniform(1, max(setback, 1.5))))
        for _ in range(rng.poisson(sty.bushes)):
            b.put(objects.bush(rng, b.scale()), rng.uniform(a, c), side * (lot + rng.uniform(0.8, max(setback, 1.2))))
        if setback > 6 and rng.random() < sty.driveway_cars:
            b.put(b.road_user("car", b.instance()), mid, side * (lot + setback / 2), yaw=side * np.pi / 2)


def _hedge(b: _Builder, a: float, c: float, d: float) -> None:
    """A hedge: a lumpy box ribbon along the lot line."""
    h, w = b.rng.uniform(0.8, 1.8), b.rng.uniform(0.6, 1.0)
    look = {"cls": ID["vegetation"], **_cls_look("vegetation")}
    parts = [strip(b.path, a, c, d - w / 2, d - w / 2, -0.3, h, **look),
             strip(b.path, a, c, d - w / 2, d + w / 2, h, h, **look),
             strip(b.path, a, c, d + w / 2, d + w / 2, -0.3, h, **look)]
    for m in parts:
        m.vertices += b.rng.normal(0, 0.06, m.vertices.shape)
    b.parts += parts


def _building(b: _Builder, s: float, d_front: float, width: float, side: int) -> None:
    """A building whose façade faces the street at ``d_front``: one or two boxes with a grid of windows."""
    rng, sty = b.rng, b.style
    depth, height = _u(rng, sty.building_depth), _u(rng, sty.building_height)
    tone = np.clip(COLOURS[ID["building"]].astype(int) + rng.integers(-60, 60, 3), 0, 255)
    look = {"colour": tone, "reflectivity": float(rng.uniform(0.2, 0.6))}
    inst = 0
    # local frame at the façade centre: x along the street, y away from it (side-dependent)
    # boxes reach 1 m below the street so that hills and bumps never show a gap under them
    parts = [box((0, side * depth / 2, (height - 1) / 2), (width, depth, height + 1), ID["building"], instance=inst,
                 **look)]
    if rng.random() < 0.35:
        w2, d2, h2 = width * rng.uniform(0.3, 0.6), depth * rng.uniform(0.5, 1.2), height * rng.uniform(0.5, 1.4)
        x2 = rng.choice([-1, 1]) * (width - w2) / 2
        parts.append(box((x2, side * (depth + d2 / 2 - 1.0), (h2 - 1) / 2), (w2, d2, h2 + 1), ID["building"], **look))
    floor = rng.uniform(2.8, 3.5)
    cols = np.arange(-width / 2 + 1.5, width / 2 - 1.0, rng.uniform(2.2, 3.5))
    rows = np.arange(1.0, height - 1.0, floor)
    if len(cols) and len(rows):
        xs, zs = np.meshgrid(cols, rows)
        xs, zs = xs.ravel(), zs.ravel()
        y = -side * 0.03
        ww, wh = 1.1, 1.4
        corners = np.stack([np.column_stack([xs, np.full_like(xs, y), zs]),
                            np.column_stack([xs + ww, np.full_like(xs, y), zs]),
                            np.column_stack([xs + ww, np.full_like(xs, y), zs + wh]),
                            np.column_stack([xs, np.full_like(xs, y), zs + wh])], 1).reshape(-1, 3)
        k = 4 * np.arange(len(xs))[:, None]
        tris = np.concatenate([k + [0, 1, 2], k + [0, 2, 3]])
        parts.append(make(corners, tris, ID["building"], reflectivity=0.05, colour=(50, 60, 75)))
    b.put(concat(parts), s, d_front)


def _furniture(b: _Builder, cross: list[float], blocked: list[tuple[float, float]]) -> None:
    """Street trees, lights, signs, bins, barriers and cones, parked vehicles and standing pedestrians."""
    st, sty, rng, L = b.street, b.style, b.rng, b.path.length

    def along(per_100m: float) -> np.ndarray:
        """Random sorted stations, ``per_100m`` on average, outside the junctions."""
        s = np.sort(rng.uniform(0, L, rng.poisson(per_100m * L / 100)))
        for h0, h1 in blocked:
            s = s[(s <= h0 - 1) | (s >= h1 + 1)]
        return s

    for side in (-1, 1):
        e = st.curb_d(side)
        if sty.tree_spacing > 0 and st.verge >= 1.0:
            for s in along(100 / sty.tree_spacing):
                b.put(objects.tree(rng, 0, b.scale()), s, side * (e + st.sidewalk + st.verge / 2))
        for s in along(100 / sty.light_spacing):
            b.put(objects.street_light(rng, side), s, side * (e + 0.4))
        signs = list(along(100 / sty.sign_spacing)) + [c - side * 8 for c in cross]
        for s in signs:
            b.put(objects.sign(rng), s, side * (e + 0.35), yaw=0.0 if side < 0 else np.pi)
        for s in along(sty.furniture_per_100m / 2):
            b.put(objects.street_object(rng), s, side * (e + st.sidewalk - 0.5), yaw=rng.uniform(-0.2, 0.2),
                  z=st.curb)
        for s in along(sty.standing_per_100m / 2):
            b.put(objects.person(rng, b.instance()), s, side * (e + rng.uniform(0.3, st.sidewalk)),
                  yaw=rng.uniform(-np.pi, np.pi), z=st.curb)
        park = st.parking[0 if side < 0 else 1]
        for s in along(sty.barriers_per_100m / 2):  # road works: in the parking lane, else at the curb
            d, z = (side * (st.half + park / 2), 0.0) if park > 0 else (side * (e + 0.4), st.curb)
            n = int(rng.integers(2, 6))
            if park > 0 and not b.free(side, s - 0.5, s + 2.2 * n):  # a floor vehicle parks there
                continue
            for k in range(n):
                b.put(objects.barrier(rng) if rng.random() < 0.5 else objects.traffic_cone(rng), s + 2.2 * k, d, z=z)
        spots = along(sty.parked_per_100m)
        for s in spots[np.diff(spots, prepend=-np.inf) > 9.0]:  # one vehicle per 9 m slot
            kind = _weighted(rng, sty.parked_mix)
            if kind == "bicycle":
                b.put(b.road_user(kind, b.instance()), s, side * (e + st.sidewalk - 0.4), yaw=np.pi / 2, z=st.curb)
            elif park > 0 and b.take(side, s - 4.5, s + 4.5):  # the floors' vehicles parked first
                b.put(b.road_user(kind, b.instance()), s, side * (st.half + park / 2), yaw=rng.normal(0, 0.03))


def _traffic(b: _Builder, ego_s0: float, ego_speed: float, ego_lane: float) -> None:
    """Moving vehicles in every lane (right-hand traffic), cyclists near the curb, pedestrians on sidewalks."""
    st, sty, rng, L = b.street, b.style, b.rng, b.path.length
    lanes = st.lane_centres()
    for _ in range(rng.poisson(sty.moving_per_100m * L / 100)):
        kind = _weighted(rng, sty.moving_mix)
        d = rng.choice(lanes)
        forward = d <= 0  # right-hand traffic; a single or middle lane (d = 0) goes with the ego
        if kind == "bicyclist":
            d, speed = (-1 if forward else 1) * (st.half - 0.6), rng.uniform(3, 6)
        else:
            speed = rng.uniform(5, 13)
        s0 = rng.uniform(0, L)
        # A vehicle that stays close to the sensor in every scan leaves most of the world's car points as a trail:
        # one beside the ego overtakes it or falls behind; one in the ego's lane keeps a far gap at its speed.
        if forward and kind != "bicyclist" and d != ego_lane:
            speed = max(ego_speed + rng.choice([-1, 1]) * rng.uniform(4, 7), 2.0)
        if d == ego_lane:
            speed = ego_speed
            s0 = ego_s0 + rng.choice([-1, 1]) * rng.uniform(25, 60)
        b.movers.append(Mover(b.road_user(kind, b.instance()), s0, float(d), speed if forward else -speed))
    for _ in range(rng.poisson(sty.pedestrians_per_100m * L / 100)):
        side = rng.choice([-1, 1])
        d = side * (st.curb_d(side) + rng.uniform(0.3, max(st.sidewalk - 0.3, 0.4)))
        mesh = b.road_user("pedestrian", b.instance())
        mesh.vertices[:, 2] += st.curb
        b.movers.append(Mover(mesh, rng.uniform(0, L), float(d), rng.choice([-1, 1]) * rng.uniform(0.8, 1.7)))


def build_world(style: StyleConfig, rng: np.random.Generator, duration: float, margin: float = 90.0) -> World:
    """A street long enough for the ego to drive ``duration`` seconds with ``margin`` metres of view each end."""
    ego_speed = _u(rng, style.ego_speed)
    length = ego_speed * duration + 2 * margin
    path = make_centre_line(length, style, rng)
    lanes = int(rng.integers(style.lanes[0], style.lanes[1] + 1))
    parking = tuple(style.parking_width if rng.random() < style.parking_lane_prob else 0.0 for _ in range(2))
    if not any(parking) and set(style.floor_parked) & set(SLOT_LENGTH):
        parking = (0.0, style.parking_width)  # parked class floors need a parking lane: the left one
    street = Street(half=_u(rng, style.road_width) / 2, lanes=lanes, parking=parking,
                    sidewalk=_u(rng, style.sidewalk_width), curb=style.curb_height, verge=_u(rng, style.verge_width),
                    ground=ID["soil"] if rng.random() < style.soil_prob else ID["grass"])
    b = _Builder(path, street, style, rng)
    cross = _intersections(path, style, rng, margin)
    cross_w = 2 * street.half
    blocked = [(c - cross_w / 2 - street.sidewalk - 1, c + cross_w / 2 + street.sidewalk + 1) for c in cross]
    _ground(b, cross, cross_w)
    _floors(b, margin, ego_speed, duration)  # first: the floors' vehicles take their parking slots before the rest
    for side in (-1, 1):
        _lots(b, side, blocked)
    _furniture(b, cross, blocked)
    ego_lane = float(street.lane_centres()[0])
    _traffic(b, margin, ego_speed, ego_lane)
    azimuth, elevation = rng.uniform(0, 2 * np.pi), rng.uniform(np.deg2rad(20), np.deg2rad(70))
    sun = np.array([np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth), np.sin(elevation)])
    return World(path, street, concat(b.parts), b.movers, margin, ego_speed, ego_lane, cross, sun)


def _intersections(path: CentreLine, style: StyleConfig, rng: np.random.Generator, margin: float) -> list[float]:
    """Stations of cross streets: on straight pieces, about ``intersection_spacing`` apart."""
    if style.intersection_spacing <= 0:
        return []
    out: list[float] = []
    s = rng.uniform(0.3, 1.0) * style.intersection_spacing
    while s < path.length - 30:
        i = int(s / DS)
        if path.straight[max(i - 20, 0):i + 20].all() and s > 30:
            out.append(float(s))
            s += rng.uniform(0.6, 1.4) * style.intersection_spacing
        else:
            s += 10
    return out


SLOT_LENGTH = {"car": 5.5, "truck": 10.0, "other_vehicle": 9.0, "bus": 14.0}  # parking slot (m)
# floors lie within this many metres of the ego's driven stretch: parked vehicles, seen from afar, farther out
VIEW_MARGIN = {"vehicle": 60.0, "sidewalk": 15.0}


def _floors(b: _Builder, ego_s0: float, ego_speed: float, duration: float) -> None:
    """The class floors: ``style.floor_parked`` road users parked (or standing) along the stretch the ego drives,
    and ``style.floor_passing`` ones timed to pass the ego during the sequence, so that every class is seen in
    every sequence however the random draws fall. Built before the random street furniture and parked vehicles,
    so that the floors' vehicles find free parking slots (largest first) instead of driving past in the
    oncoming lane, which made most target truck points moving trails. Sidewalk objects are spread evenly along
    the stretch and passing times evenly over the sequence (kinds shuffled), so that floors do not hide one
    another."""
    rng = b.rng
    parked = [k for k, n in b.style.floor_parked.items() for _ in range(int(n))]
    passing = [k for k, n in b.style.floor_passing.items() for _ in range(int(n))]
    walk = [str(k) for k in rng.permutation([k for k in parked if k not in SLOT_LENGTH])]
    lo, hi = ego_s0 - VIEW_MARGIN["sidewalk"], ego_s0 + ego_speed * duration + VIEW_MARGIN["sidewalk"]
    for i, kind in enumerate(walk):
        _on_sidewalk(b, kind, lo + (i + rng.uniform(0.1, 0.9)) * (hi - lo) / len(walk), 1 if i % 2 else -1)
    view = (ego_s0 - VIEW_MARGIN["vehicle"], ego_s0 + ego_speed * duration + VIEW_MARGIN["vehicle"])
    vehicles = sorted((k for k in parked if k in SLOT_LENGTH), key=lambda k: -SLOT_LENGTH[k])
    passing += [k for k in vehicles if not _park(b, k, view)]  # no free slot: it passes by
    for i, kind in enumerate(rng.permutation(passing)):
        _pass(b, str(kind), ego_s0, ego_speed, duration * (0.1 + 0.8 * (i + rng.uniform()) / len(passing)))


def _on_sidewalk(b: _Builder, kind: str, s: float, side: int) -> None:
    """A two-wheeler parked on the sidewalk, a standing pedestrian, or a barrier or cone at the curb."""
    st, rng = b.street, b.rng
    e = st.curb_d(side)
    if kind in ("bicycle", "motorcycle"):  # along the street: the wheels face the road (and the sensor)
        b.put(b.road_user(kind, b.instance()), s, side * (e + st.sidewalk - 0.4), yaw=rng.normal(0, 0.2), z=st.curb)
    elif kind == "pedestrian":
        b.put(b.road_user(kind, b.instance()), s, side * (e + rng.uniform(0.3, st.sidewalk)),
              yaw=rng.uniform(-np.pi, np.pi), z=st.curb)
    else:
        mesh = objects.barrier(rng) if kind == "barrier" else objects.traffic_cone(rng)
        b.put(mesh, s, side * (e + 0.4), z=st.curb)


def _park(b: _Builder, kind: str, view: tuple[float, float]) -> bool:
    """Park one vehicle of ``kind`` in a free slot of a parking lane inside ``view``; False if none is free."""
    st, rng = b.street, b.rng
    side = int(rng.choice([-1, 1]))
    sides = [x for x in (side, -side) if st.parking[0 if x < 0 else 1] > 0]
    half = SLOT_LENGTH[kind] / 2
    for _ in range(30):
        for x in sides:
            s = rng.uniform(*view)
            if b.take(x, s - half, s + half):
                park = st.parking[0 if x < 0 else 1]
                b.put(b.road_user(kind, b.instance()), s, x * (st.half + park / 2), yaw=rng.normal(0, 0.03))
                return True
    return False


def _pass(b: _Builder, kind: str, ego_s0: float, ego_speed: float, t_pass: float) -> None:
    """One moving ``kind`` whose path crosses the ego's station at time ``t_pass``: vehicles in an oncoming lane,
    bicyclists at the far curb, pedestrians on a sidewalk."""
    st, rng = b.street, b.rng
    if kind == "pedestrian":
        side = int(rng.choice([-1, 1]))
        d, speed = side * (st.curb_d(side) + rng.uniform(0.3, max(st.sidewalk - 0.3, 0.4))), rng.uniform(0.8, 1.7)
        speed *= rng.choice([-1, 1])
    elif kind == "bicyclist":
        d, speed = st.half - 0.6, -rng.uniform(3, 6)
    else:
        # oncoming lanes only: a vehicle that keeps pace beside the ego would hide half of every scan
        lanes = [float(x) for x in st.lane_centres() if x > 0] or [float(st.half - 1.0)]
        d, speed = float(rng.choice(lanes)), -rng.uniform(5, 13)
    s0 = ego_s0 + (ego_speed - speed) * t_pass
    mesh = b.road_user(kind, b.instance())
    if kind == "pedestrian":
        mesh.vertices[:, 2] += st.curb
    b.movers.append(Mover(mesh, float(s0), float(d), float(speed)))
