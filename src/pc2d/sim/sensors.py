"""Sensors by ray casting (Open3D ``RaycastingScene``): a spinning LiDAR and a pinhole camera.

The static world is one raycasting scene built once per sequence; the movers, posed per scan, form a second
small scene. Both are cast and the nearer hit wins, so moving objects occlude the world and vice versa.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pc2d.sim import photo
from pc2d.sim.config import AppearanceConfig, LidarConfig
from pc2d.sim.meshes import Mesh

_SUN = np.array([0.35, 0.25, 0.9]) / np.linalg.norm([0.35, 0.25, 0.9])  # default direction toward the sun
_SKY_LOW, _SKY_HIGH = np.array([205.0, 220.0, 235.0]), np.array([110.0, 150.0, 215.0])


def _scene(mesh: Mesh):
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    if mesh.num_triangles:
        scene.add_triangles(o3d.core.Tensor(mesh.vertices.astype(np.float32)),
                            o3d.core.Tensor(mesh.triangles.astype(np.uint32)))
    return scene


@dataclass
class Hits:
    """What each ray hit (``t`` is inf for a miss; attributes of misses are zeros)."""

    t: np.ndarray  # (R,) float64 distance along the unit ray
    normal: np.ndarray  # (R, 3) unit normal facing the ray origin
    cls: np.ndarray  # (R,) world class
    instance: np.ndarray  # (R,)
    moving: np.ndarray  # (R,) bool
    reflectivity: np.ndarray  # (R,)
    colour: np.ndarray  # (R, 3) uint8


class Caster:
    """Casts rays against a static mesh (scene built once) and a per-scan dynamic mesh."""

    def __init__(self, static: Mesh):
        self.static = static
        self.scene = _scene(static)
        self._dynamic: tuple[Mesh, object] | None = None  # the last dynamic mesh and its scene

    def _dynamic_scene(self, dynamic: Mesh):
        """The raycasting scene of ``dynamic``, reused while the same mesh object is cast (LiDAR, then camera)."""
        if self._dynamic is None or self._dynamic[0] is not dynamic:
            self._dynamic = (dynamic, _scene(dynamic))
        return self._dynamic[1]

    def cast(self, origins: np.ndarray, dirs: np.ndarray, dynamic: Mesh) -> Hits:
        """Nearest hit of each ray (origins (R, 3) or (3,), unit dirs (R, 3), world frame)."""
        import open3d as o3d

        rays = np.empty((len(dirs), 6), np.float32)
        rays[:, :3], rays[:, 3:] = origins, dirs
        rays_t = o3d.core.Tensor(rays)
        hits = [(self.static, self.scene.cast_rays(rays_t))]
        if dynamic.num_triangles:
            hits.append((dynamic, self._dynamic_scene(dynamic).cast_rays(rays_t)))
        t_all = np.stack([h["t_hit"].numpy().astype(np.float64) for _, h in hits])
        which = np.argmin(t_all, 0)
        t = t_all[which, np.arange(len(dirs))]
        hit = np.isfinite(t)
        out = Hits(t, np.zeros((len(dirs), 3)), np.zeros(len(dirs), np.int64), np.zeros(len(dirs), np.int64),
                   np.zeros(len(dirs), bool), np.zeros(len(dirs), np.float32), np.zeros((len(dirs), 3), np.uint8))
        for k, (mesh, h) in enumerate(hits):
            sel = hit & (which == k)
            prim = h["primitive_ids"].numpy()[sel].astype(np.int64)
            n = h["primitive_normals"].numpy()[sel].astype(np.float64)
            n *= -np.sign(np.sum(n * dirs[sel], 1, keepdims=True) + 1e-12)
            out.normal[sel], out.cls[sel], out.instance[sel] = n, mesh.cls[prim], mesh.instance[prim]
            out.reflectivity[sel], out.colour[sel], out.moving[sel] = mesh.reflectivity[prim], mesh.colour[prim], k == 1
        return out


def beam_directions(cfg: LidarConfig) -> tuple[np.ndarray, np.ndarray]:
    """Unit ray directions in the sensor frame (beam-major, azimuth from +x counter-clockwise) and ring ids."""
    elev = np.deg2rad(np.linspace(cfg.fov_up_deg, cfg.fov_down_deg, cfg.beams))
    az = np.linspace(0, 2 * np.pi, cfg.azimuth_steps, endpoint=False)
    e, a = np.meshgrid(elev, az, indexing="ij")
    dirs = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], -1).reshape(-1, 3)
    ring = np.repeat(np.arange(cfg.beams), cfg.azimuth_steps)
    return dirs, ring


def beam_gains(cfg: LidarConfig) -> np.ndarray:
    """Fixed per-beam intensity gains of a sensor model (the same for every scan and every seed)."""
    u = np.random.default_rng(list(cfg.model.encode())).uniform(-1, 1, cfg.beams)
    return 1 + cfg.beam_gain_spread * u


@dataclass
class LidarScan:
    """One scan in the sensor frame, with per-point ground truth from the world."""

    points: np.ndarray  # (N, 3) float32
    intensity: np.ndarray  # (N,) float32 (in [0, 1] or 0..255 per the sensor's intensity_scale)
    ring: np.ndarray  # (N,) int64
    cls: np.ndarray  # (N,) world class
    instance: np.ndarray  # (N,)
    moving: np.ndarray  # (N,) bool


def lidar_scan(caster: Caster, dynamic: Mesh, world_from_sensor: np.ndarray, cfg: LidarConfig,
               rng: np.random.Generator, beams: tuple[np.ndarray, np.ndarray] | None = None) -> LidarScan:
    """Cast every beam, then apply range limits, dropout, range noise and the intensity response curve.

    ``beams`` is ``beam_directions(cfg)``, computed once per sequence by the caller.
    """
    dirs, ring = beams if beams is not None else beam_directions(cfg)
    R, o = world_from_sensor[:3, :3], world_from_sensor[:3, 3]
    h = caster.cast(o, dirs @ R.T, dynamic)
    cos = np.abs(np.sum(h.normal * (dirs @ R.T), 1))
    rel = np.where(np.isfinite(h.t), h.t, cfg.max_range) / cfg.max_range
    p_drop = cfg.dropout + cfg.far_dropout * rel ** 2 + cfg.grazing_dropout * (1 - cos) ** 4
    u = rng.random(len(dirs))
    noise = rng.standard_normal(len(dirs), dtype=np.float32) * cfg.range_noise
    i_noise = rng.standard_normal(len(dirs), dtype=np.float32) * cfg.intensity_noise
    keep = np.isfinite(h.t) & (h.t >= cfg.min_range) & (h.t <= cfg.max_range) & (u >= p_drop)
    t = h.t[keep] + noise[keep]
    value = (beam_gains(cfg)[ring[keep]] * h.reflectivity[keep] ** cfg.intensity_gamma * cos[keep] ** cfg.incidence_exp
             / (1 + (h.t[keep] / cfg.range_falloff) ** 2) + i_noise[keep])
    intensity = np.clip(value, 0, 1) * cfg.intensity_scale
    if cfg.intensity_scale > 1:
        intensity = np.round(intensity)
    return LidarScan((dirs[keep] * t[:, None]).astype(np.float32), intensity.astype(np.float32), ring[keep],
                     h.cls[keep], h.instance[keep], h.moving[keep])


@dataclass
class CameraImage:
    """A rendered image and its per-pixel ground truth."""

    rgb: np.ndarray  # (H, W, 3) uint8
    cls: np.ndarray  # (H, W) world class (0 for sky)
    moving: np.ndarray  # (H, W) bool


def render_camera(caster: Caster, dynamic: Mesh, K: np.ndarray, cam_from_world: np.ndarray, width: int, height: int,
                  rng: np.random.Generator, noise: float = 3.0, sun: np.ndarray = _SUN,
                  look: AppearanceConfig | None = None, scale: float = 1.0) -> CameraImage:
    """Ray cast one ray per pixel centre (OpenCV pinhole, pixel (u, v) at integer coordinates) and shade it
    with a sun (unit vector toward it), an ambient term, distance fog and a sky gradient; ``look`` adds a
    photo's texture, exposure, blur and noise (``pc2d.sim.photo``; ``scale``: image size / full size)."""
    u, v = np.meshgrid(np.arange(width), np.arange(height))
    d_cam = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u, float)], -1).reshape(-1, 3)
    d_cam /= np.linalg.norm(d_cam, axis=1, keepdims=True)
    world_from_cam = np.linalg.inv(cam_from_world)
    dirs = d_cam @ world_from_cam[:3, :3].T
    h = caster.cast(world_from_cam[:3, 3], dirs, dynamic)
    hit = np.isfinite(h.t)
    look = look or AppearanceConfig()
    light = 0.45 + 0.55 * np.clip(h.normal @ sun, 0, 1)
    if look.texture:
        where = world_from_cam[:3, 3] + dirs[hit] * h.t[hit, None]
        light[hit] *= photo.surface_texture(where, look)
    fog = 1 - np.exp(-np.where(hit, h.t, 0) / 400.0)
    sky = _SKY_LOW + (_SKY_HIGH - _SKY_LOW) * np.clip(dirs[:, 2:3] * 3, 0, 1)
    colour = h.colour * light[:, None] * (1 - fog[:, None]) + sky * fog[:, None]
    colour = np.where(hit[:, None], colour, sky)
    if look != AppearanceConfig():
        colour = photo.finish(colour.reshape(height, width, 3), look, rng, scale).reshape(-1, 3)
    colour = colour + rng.standard_normal(colour.shape, dtype=np.float32) * noise
    rgb = np.clip(np.round(colour), 0, 255).astype(np.uint8).reshape(height, width, 3)
    return CameraImage(rgb, h.cls.reshape(height, width), h.moving.reshape(height, width))
