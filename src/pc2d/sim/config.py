"""Configuration of the synthetic world: format, sizes, the LiDAR and camera models and the scene style.

Presets (``configs/sim/``) are merged in this order: the dataclass defaults, ``lidar/<lidar_model>.yaml``,
the format's defaults (``semantickitti.yaml``, ``nuscenes.yaml``, ``synlidar.yaml``: sensor AND scene style of
that domain), the size preset's section for the format (``tiny.yaml``, ``demo.yaml``), then ``key=value``
overrides. See ``load_sim_config``.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

from pc2d.config import load_config, load_yaml, preset_path
from pc2d.errors import ConfigError

SIM_FORMATS = ("semantickitti", "nuscenes", "synlidar")  # the native formats the synthetic world writes
_VEHICLES = ("car", "truck", "bus", "other_vehicle", "motorcycle")
FLOOR_KINDS = {"floor_parked": (*_VEHICLES, "bicycle", "pedestrian", "barrier", "traffic_cone"),
               "floor_passing": ("car", "truck", "bus", "other_vehicle", "bicyclist", "motorcyclist", "pedestrian")}


@dataclass
class LidarConfig:
    """A spinning LiDAR: geometry, timing, imperfections and intensity response."""

    model: str = "hdl64"
    beams: int = 64
    fov_up_deg: float = 2.0
    fov_down_deg: float = -24.8
    azimuth_steps: int = 2048
    rate_hz: float = 10.0
    mount_height: float = 1.73  # LiDAR above the ground (m)
    mount_forward: float = 0.0  # LiDAR ahead of the vehicle origin (m)
    min_range: float = 2.0
    max_range: float = 100.0
    range_noise: float = 0.02  # std of the range error (m)
    dropout: float = 0.02  # random dropout probability
    far_dropout: float = 0.3  # extra dropout at max range, grows with (range / max_range)^2
    grazing_dropout: float = 0.5  # extra dropout at grazing incidence, grows with (1 - cos)^4
    intensity_scale: float = 1.0  # 1: remission in [0, 1]; 255: integer intensity 0..255
    intensity_gamma: float = 0.8  # response curve: reflectivity ** gamma
    incidence_exp: float = 0.6  # ... * cos(incidence) ** incidence_exp
    range_falloff: float = 80.0  # ... / (1 + (range / range_falloff) ** 2)
    intensity_noise: float = 0.03  # std of additive intensity noise (before scaling)
    beam_gain_spread: float = 0.0  # per-beam intensity gains in 1 +- spread (uncalibrated lasers: striping)


@dataclass
class AppearanceConfig:
    """What makes a photo differ from a render of camera-colourised points (``pc2d.sim.photo``).

    A flat-shaded image (all zeros) gives every surface one colour, and a point that takes its colour from it
    renders exactly as the photo looked: no camera-to-render gap. Real photos carry fine surface texture (which
    sparse points alias), a different exposure and white balance in every frame (so points coloured from several
    frames disagree), lens blur (colours bleed across object edges), vignetting and signal-dependent noise.
    """

    texture: float = 0.0  # amplitude of a multiplicative surface texture, fixed to the world's surfaces
    texture_scale: float = 0.15  # m: wavelength of the finest of its two octaves
    exposure: float = 0.0  # std of the per-image exposure, in stops (log2 of the gain)
    white_balance: float = 0.0  # std of the per-image, per-channel gains
    vignetting: float = 0.0  # brightness lost in the image corners (share)
    blur: float = 0.0  # sigma of the Gaussian lens blur, pixels of the full-size image
    shot_noise: float = 0.0  # signal-dependent noise: std = shot_noise x sqrt(value) (0..255 scale)


@dataclass
class CameraConfig:
    """Pinhole cameras rendered by ray casting: KITTI image_2, or the nuScenes ``channels`` (one size, one lens)."""

    enabled: bool = True
    width: int = 1241
    height: int = 376
    focal: float = 718.856  # pixels at full size
    scale: float = 1.0  # multiplies width, height and focal (smaller images for tests and the demo)
    every: int = 1  # render every n-th scan (nuScenes: key frames only, every keyframe_every-th sweep)
    mount_forward: float = 0.27  # camera ahead of the LiDAR (SemanticKITTI) / of the ego origin (nuScenes)
    mount_height: float = 1.65  # camera above the ground (m)
    noise: float = 3.0  # std of per-pixel colour noise (0..255 scale)
    # nuScenes: the channels rendered on key frames, each at its yaw (pc2d.datasets.nuscenes.CAMERAS), all at the
    # mount above; CAM_FRONT alone keeps datasets small and fast, all six are what the authors colourise from
    channels: list[str] = field(default_factory=lambda: ["CAM_FRONT"])
    appearance: AppearanceConfig = field(default_factory=AppearanceConfig)


@dataclass
class StyleConfig:
    """Scene style of a domain: street layout, buildings, vegetation, street furniture, object mix."""

    road_width: list[float] = field(default_factory=lambda: [6.0, 8.0])
    lanes: list[int] = field(default_factory=lambda: [2, 2])
    parking_lane_prob: float = 0.4  # per side of the street
    parking_width: float = 2.3
    sidewalk_width: list[float] = field(default_factory=lambda: [1.5, 2.5])
    curb_height: float = 0.12
    verge_width: list[float] = field(default_factory=lambda: [1.0, 4.0])  # strip between sidewalk and lots
    soil_prob: float = 0.3  # verge/yard of soil instead of grass
    lot_width: list[float] = field(default_factory=lambda: [12.0, 25.0])
    building_prob: float = 0.7
    setback: list[float] = field(default_factory=lambda: [4.0, 12.0])
    building_depth: list[float] = field(default_factory=lambda: [8.0, 16.0])
    building_height: list[float] = field(default_factory=lambda: [4.0, 10.0])
    fence_prob: float = 0.3  # lot boundary: fence, wall or hedge, else open
    wall_prob: float = 0.1
    hedge_prob: float = 0.25
    tree_spacing: float = 12.0  # mean spacing of street trees on the verge (m); 0 = none
    yard_trees: float = 1.0  # mean trees per lot
    bushes: float = 2.0  # mean bushes per lot
    light_spacing: float = 30.0  # street lights (m)
    sign_spacing: float = 40.0  # traffic signs (m), plus signs at every intersection
    intersection_spacing: float = 120.0  # mean distance between cross streets (m); 0 = none
    curve_prob: float = 0.4  # share of curved street pieces
    hill_amplitude: float = 1.0  # amplitude of the street's elevation profile (m), wavelengths 150-400 m
    terrain_roughness: float = 0.1  # amplitude of the bumps of verges and yards (m)
    parked_per_100m: float = 8.0  # parked vehicles per 100 m and side
    driveway_cars: float = 0.4  # mean cars parked in the front yard per lot
    parked_mix: dict[str, float] = field(
        default_factory=lambda: {"car": 0.85, "truck": 0.05, "other_vehicle": 0.03, "motorcycle": 0.04,
                                 "bicycle": 0.03})
    moving_per_100m: float = 3.0  # moving road users per 100 m
    moving_mix: dict[str, float] = field(
        default_factory=lambda: {"car": 0.7, "truck": 0.08, "bus": 0.04, "other_vehicle": 0.03,
                                 "bicyclist": 0.1, "motorcyclist": 0.05})
    pedestrians_per_100m: float = 2.0  # walking (moving) pedestrians
    standing_per_100m: float = 1.0  # standing (static) pedestrians
    furniture_per_100m: float = 2.0  # bins, benches, boxes on sidewalks
    barriers_per_100m: float = 0.0  # road works: barriers and cones
    object_scale: list[float] = field(default_factory=lambda: [0.95, 1.05])
    ego_speed: list[float] = field(default_factory=lambda: [7.0, 11.0])  # m/s
    # Class floors: road users added on top of the random ones, inside the stretch the ego sees, so that every
    # class appears in every sequence (parked: car, truck, bus, other_vehicle, motorcycle, bicycle, pedestrian
    # (standing), barrier, traffic_cone; passing: car, truck, bus, other_vehicle, bicyclist, motorcyclist,
    # pedestrian (walking)).
    floor_parked: dict[str, int] = field(default_factory=dict)
    floor_passing: dict[str, int] = field(default_factory=dict)


@dataclass
class SimConfig:
    """One synthetic dataset: format, sequence (scene) names, scans per sequence, sensors and style."""

    format: str = "semantickitti"
    seed: int = 0
    sequences: list[str] = field(default_factory=lambda: ["00"])
    num_scans: int = 40
    keyframe_every: int = 10  # nuScenes: every n-th sweep is a key frame (2 Hz at 20 Hz)
    location: str = "singapore-onenorth"  # nuScenes log location
    lidar_model: str = "hdl64"
    lidar: LidarConfig = field(default_factory=LidarConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    style: StyleConfig = field(default_factory=StyleConfig)


def load_sim_config(fmt: str, preset: str | list[str] | None = "tiny", overrides: Iterable[str] = (),
                    lidar: str | None = None) -> SimConfig:
    """The config of format ``fmt``: format defaults, each size preset's section for it in order, then
    overrides."""
    if fmt not in SIM_FORMATS:
        raise ConfigError(f"unknown format {fmt!r}; choose one of {', '.join(SIM_FORMATS)}")
    layers: list[dict[str, Any]] = [load_yaml(preset_path(fmt, "sim"))]
    for name in [preset] if isinstance(preset, str) else preset or []:
        layers.append(load_yaml(preset_path(name, "sim")).get(fmt, {}) or {})
    overrides = list(overrides)
    base = load_config(SimConfig, layers, overrides)
    model = lidar or base.lidar_model
    sensor = {"lidar_model": model, "lidar": load_yaml(preset_path(model, "sim/lidar"))}
    cfg = load_config(SimConfig, [sensor, *layers, {"lidar_model": model}], overrides)
    cfg.format = fmt
    check(cfg)
    return cfg


def check(cfg: SimConfig) -> None:
    """Reject configs that cannot make a dataset, with the key to fix."""
    problems = []
    if not cfg.sequences or len(set(cfg.sequences)) != len(cfg.sequences):
        problems.append(f"sequences must be distinct names, at least one (got {cfg.sequences})")
    if cfg.num_scans < 1 or cfg.keyframe_every < 1:
        problems.append("num_scans and keyframe_every must be >= 1")
    if cfg.lidar.beams < 1 or cfg.lidar.azimuth_steps < 1 or cfg.lidar.rate_hz <= 0:
        problems.append("lidar.beams, lidar.azimuth_steps and lidar.rate_hz must be positive")
    if not 0 < cfg.lidar.min_range < cfg.lidar.max_range:
        problems.append("need 0 < lidar.min_range < lidar.max_range")
    if cfg.style.lanes[0] < 1 or cfg.style.lanes[1] < cfg.style.lanes[0]:
        problems.append("style.lanes must be [min, max] with 1 <= min <= max")
    problems += _channel_problems(cfg)
    look = cfg.camera.appearance
    if min(look.texture, look.texture_scale, look.exposure, look.white_balance, look.vignetting, look.blur,
           look.shot_noise) < 0 or look.texture >= 1 or look.vignetting >= 1 or look.texture_scale == 0:
        problems.append("camera.appearance: values must be >= 0, texture and vignetting < 1, texture_scale > 0")
    for key in ("floor_parked", "floor_passing"):
        table = getattr(cfg.style, key)
        unknown = sorted(set(table) - set(FLOOR_KINDS[key]))
        if unknown:
            problems.append(f"style.{key}: unknown kinds {unknown}; known: {', '.join(FLOOR_KINDS[key])}")
        if any(int(n) < 0 for n in table.values()):
            problems.append(f"style.{key}: counts must be >= 0")
    if problems:
        raise ConfigError("sim config: " + "; ".join(problems))


def _channel_problems(cfg: SimConfig) -> list[str]:
    """camera.channels: distinct nuScenes cameras, at least one; other formats have their one camera."""
    from pc2d.datasets.nuscenes import CAMERAS

    channels = cfg.camera.channels
    if cfg.format != "nuscenes":
        return [] if channels == CameraConfig().channels else ["camera.channels is a nuScenes setting"]
    unknown = sorted(set(channels) - set(CAMERAS))
    if not channels or len(set(channels)) != len(channels) or unknown:
        return [f"camera.channels must be distinct nuScenes cameras ({', '.join(CAMERAS)}), at least one "
                f"(got {channels})"]
    return []
