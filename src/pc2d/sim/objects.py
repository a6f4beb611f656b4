"""Procedural object meshes in their local frame (x forward, y left, z up, standing on z = 0).

Each builder draws its own size and look from ``rng`` so that no two objects are alike; ``scale`` widens the
size distribution per domain (the object-size knob of ``StyleConfig``).
"""

from __future__ import annotations

import numpy as np

from pc2d.sim.classes import COLOURS, ID, REFLECTIVITY
from pc2d.sim.meshes import Mesh, blob, box, concat, cylinder

_PAINT = np.array([[200, 200, 205], [25, 25, 30], [140, 20, 25], [30, 50, 130], [90, 95, 100], [240, 240, 240],
                   [20, 80, 40], [180, 150, 60], [60, 30, 20], [120, 160, 200]], np.uint8)
_CLOTHES = np.array([[30, 30, 40], [150, 30, 30], [40, 70, 150], [200, 190, 170], [60, 90, 50], [230, 120, 30]],
                    np.uint8)


def _look(rng: np.random.Generator, cls: str, palette: np.ndarray | None = None) -> dict:
    """Per-instance colour and reflectivity around the class defaults."""
    colour = palette[rng.integers(len(palette))] if palette is not None else COLOURS[ID[cls]]
    refl = float(np.clip(REFLECTIVITY[ID[cls]] * rng.uniform(0.6, 1.4), 0.02, 1.0))
    return {"colour": colour, "reflectivity": refl}


def _wheels(length: float, width: float, radius: float, cls: int, instance: int, axles: int = 2) -> list[Mesh]:
    xs = np.linspace(-length * 0.35, length * 0.35, axles)
    return [cylinder((x, y, radius), radius, 0.25, cls, segments=8, axis="y", instance=instance,
                     reflectivity=0.08, colour=(20, 20, 20)) for x in xs for y in (-width / 2 + 0.15, width / 2 - 0.15)]


def car(rng: np.random.Generator, instance: int, scale: float = 1.0, cls: str = "car") -> Mesh:
    """A car: body, cabin with dark windows, four wheels."""
    L, W = rng.uniform(3.8, 4.9) * scale, rng.uniform(1.65, 1.95) * scale
    hb, hc = rng.uniform(0.65, 0.85), rng.uniform(0.5, 0.7)
    c, look = ID[cls], _look(rng, cls, _PAINT)
    body = box((0, 0, 0.3 + hb / 2), (L, W, hb), c, instance=instance, **look)
    cab = box((-L * 0.08, 0, 0.3 + hb + hc / 2), (L * rng.uniform(0.45, 0.6), W * 0.9, hc), c, instance=instance,
              reflectivity=0.1, colour=(40, 50, 60))
    return concat([body, cab, *_wheels(L, W, 0.32, c, instance)])


def truck(rng: np.random.Generator, instance: int, scale: float = 1.0, cls: str = "truck") -> Mesh:
    """A truck or van: cab and a taller cargo box."""
    L, W, H = rng.uniform(5.5, 9.0) * scale, rng.uniform(2.1, 2.5) * scale, rng.uniform(2.6, 3.6) * scale
    c, look = ID[cls], _look(rng, cls, _PAINT)
    cab_l = 1.8
    cab = box((L / 2 - cab_l / 2, 0, 0.5 + 1.1), (cab_l, W, 2.2), c, instance=instance, **look)
    cargo = box((-cab_l / 2, 0, 0.5 + H / 2), (L - cab_l - 0.1, W, H), c, instance=instance,
                reflectivity=look["reflectivity"], colour=_PAINT[rng.integers(len(_PAINT))])
    return concat([cab, cargo, *_wheels(L, W, 0.45, c, instance, axles=3 if L > 7 else 2)])


def bus(rng: np.random.Generator, instance: int, scale: float = 1.0, cls: str = "bus") -> Mesh:
    """A bus: one long box with a band of windows."""
    L, W, H = rng.uniform(10.5, 13.0) * scale, 2.55 * scale, rng.uniform(3.0, 3.4) * scale
    c, look = ID[cls], _look(rng, cls)
    shell = box((0, 0, 0.35 + H / 2), (L, W, H), c, instance=instance, **look)
    windows = box((0, 0, 0.35 + H * 0.65), (L * 0.9, W + 0.04, H * 0.3), c, instance=instance, reflectivity=0.08,
                  colour=(30, 40, 50))
    return concat([shell, windows, *_wheels(L, W, 0.5, c, instance)])


def other_vehicle(rng: np.random.Generator, instance: int, scale: float = 1.0,
                  cls: str = "other_vehicle") -> Mesh:
    """A construction vehicle or trailer: a low chassis with an odd superstructure."""
    L, W = rng.uniform(4.0, 8.0) * scale, rng.uniform(2.0, 2.6) * scale
    c, look = ID[cls], _look(rng, cls)
    chassis = box((0, 0, 0.9), (L, W, 0.8), c, instance=instance, **look)
    top = box((rng.uniform(-L / 4, L / 4), 0, 2.0), (L * rng.uniform(0.3, 0.6), W * 0.8, rng.uniform(1.0, 1.8)), c,
              instance=instance, **look)
    return concat([chassis, top, *_wheels(L, W, 0.5, c, instance)])


def two_wheeler(rng: np.random.Generator, instance: int, motor: bool, cls: str) -> Mesh:
    """A bicycle (thin frame) or motorcycle (body block) on two wheels."""
    c = ID[cls]
    L = rng.uniform(1.9, 2.2) if motor else rng.uniform(1.6, 1.8)
    r = 0.32 if motor else 0.34
    look = _look(rng, cls, _PAINT)
    wheels = [cylinder((x, 0, r), r, 0.12 if motor else 0.04, c, segments=10, axis="y", instance=instance,
                       reflectivity=0.1, colour=(25, 25, 25)) for x in (-L / 2 + r, L / 2 - r)]
    frame = box((0, 0, r + 0.25), (L * 0.6, 0.35 if motor else 0.05, 0.45 if motor else 0.06), c, instance=instance,
                **look)
    bar = box((L / 2 - r - 0.1, 0, r + 0.55), (0.05, 0.6, 0.04), c, instance=instance, **look)
    return concat([*wheels, frame, bar])


def person(rng: np.random.Generator, instance: int, cls: str = "pedestrian", seated: bool = False) -> Mesh:
    """A person: legs, torso, arms and head; ``seated`` raises it onto a saddle (riders)."""
    c = ID[cls]
    h = rng.uniform(1.5, 1.95)
    base = 0.55 if seated else 0.0
    leg = 0.47 * h
    cloth = {"colour": _CLOTHES[rng.integers(len(_CLOTHES))],
             "reflectivity": float(REFLECTIVITY[c] * rng.uniform(0.6, 1.5))}
    parts = [box((0, y, base + leg / 2 - (0.25 if seated else 0)), (0.18, 0.14, leg), c, instance=instance, **cloth)
             for y in (-0.1, 0.1)]
    torso_z = base + leg + 0.15 * h
    parts.append(box((0, 0, torso_z), (0.25, 0.42, 0.3 * h), c, instance=instance, **cloth))
    parts += [box((0.05 if seated else 0, y, torso_z - 0.05), (0.1, 0.1, 0.3 * h), c, instance=instance, **cloth)
              for y in (-0.27, 0.27)]
    parts.append(blob((0, 0, base + 0.92 * h), (0.1, 0.09, 0.12), c, instance=instance, reflectivity=0.3,
                      colour=(220, 180, 150)))
    return concat(parts)


def rider(rng: np.random.Generator, instance: int, motor: bool) -> Mesh:
    """A bicyclist or motorcyclist: the ridden vehicle and the person on it, one instance."""
    vehicle = two_wheeler(rng, instance, motor, "ridden_motorcycle" if motor else "ridden_bicycle")
    return concat([vehicle, person(rng, instance, "motorcyclist" if motor else "bicyclist", seated=True)])


def tree(rng: np.random.Generator, instance: int, scale: float = 1.0) -> Mesh:
    """A tree: trunk cylinder and a lumpy crown."""
    trunk_h = rng.uniform(1.8, 4.0) * scale
    r = rng.uniform(0.1, 0.25) * scale
    trunk = cylinder((0, 0, -0.3), r, trunk_h + 0.8, ID["trunk"], segments=8, instance=instance,
                     **_look(rng, "trunk"))
    crown_r = rng.uniform(1.5, 3.5) * scale
    crown_h = crown_r * rng.uniform(0.8, 1.6)
    green = np.clip(COLOURS[ID["vegetation"]].astype(int) + rng.integers(-25, 25, 3), 0, 255)
    crown = blob((0, 0, trunk_h + crown_h * 0.8), (crown_r, crown_r * rng.uniform(0.8, 1.2), crown_h),
                 ID["vegetation"], rng, jitter=0.25, instance=0, colour=green,
                 reflectivity=float(REFLECTIVITY[ID["vegetation"]] * rng.uniform(0.7, 1.3)))
    return concat([trunk, crown])


def bush(rng: np.random.Generator, scale: float = 1.0) -> Mesh:
    """A bush: a squashed lumpy ellipsoid on the ground."""
    r = rng.uniform(0.4, 1.2) * scale
    return blob((0, 0, r * 0.6), (r, r * rng.uniform(0.7, 1.3), r * 0.8), ID["vegetation"], rng, jitter=0.3,
                **_look(rng, "vegetation"))


def street_light(rng: np.random.Generator, side: int) -> Mesh:
    """A street light: a tall pole with an arm reaching over the road (``side`` = +1 left of road, -1 right)."""
    h = rng.uniform(6.0, 9.0)
    arm = rng.uniform(1.0, 2.5)
    look = _look(rng, "pole")
    pole = cylinder((0, 0, 0), 0.1, h, ID["pole"], segments=8, **look)
    arm_m = box((0, -side * arm / 2, h - 0.1), (0.1, arm, 0.1), ID["pole"], **look)
    lamp = box((0, -side * arm, h - 0.2), (0.5, 0.25, 0.15), ID["pole"], **look)
    return concat([pole, arm_m, lamp])


def sign(rng: np.random.Generator) -> Mesh:
    """A traffic sign on a thin pole: a square, diamond or round panel facing -x (toward oncoming traffic)."""
    h = rng.uniform(2.0, 2.8)
    pole = cylinder((0, 0, 0), 0.04, h, ID["pole"], segments=6, **_look(rng, "pole"))
    colour = ((220, 40, 40), (30, 80, 200), (240, 200, 20), (240, 240, 240))[rng.integers(4)]
    s = rng.uniform(0.5, 0.9)
    look = {"colour": colour, "reflectivity": float(rng.uniform(0.8, 1.0))}
    kind = rng.integers(3)
    if kind == 2:
        panel = cylinder((-0.06, 0, h), s / 2, 0.04, ID["traffic_sign"], segments=12, axis="x", **look)
    else:
        panel = box((-0.06, 0, h), (0.04, s, s), ID["traffic_sign"], **look)
        if kind == 1:
            panel = panel.transform(_rot_x(np.pi / 4, (0, 0, h)))
    return concat([pole, panel])


def _rot_x(angle: float, about: tuple[float, float, float]) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    R = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = np.asarray(about) - R @ np.asarray(about)
    return T


def barrier(rng: np.random.Generator) -> Mesh:
    """A road barrier block (nuScenes movable_object.barrier)."""
    return box((0, 0, 0.45), (rng.uniform(1.5, 2.5), 0.4, 0.9), ID["barrier"], **_look(rng, "barrier"))


def traffic_cone(rng: np.random.Generator) -> Mesh:
    """A traffic cone."""
    return cylinder((0, 0, 0), 0.18, 0.7, ID["traffic_cone"], segments=8, radius_top=0.03,
                    **_look(rng, "traffic_cone"))


def street_object(rng: np.random.Generator) -> Mesh:
    """A bin, bench or electric box on the sidewalk (other_object)."""
    size = ((0.6, 0.6, 1.0), (1.6, 0.5, 0.8), (0.8, 0.5, 1.3))[rng.integers(3)]
    return box((0, 0, size[2] / 2), size, ID["other_object"], **_look(rng, "other_object"))
