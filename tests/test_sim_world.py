"""The procedural world: primitives, the centre line, the street layout, its style knobs."""

from __future__ import annotations

import numpy as np

from pc2d.sim.classes import ID
from pc2d.sim.config import StyleConfig, load_sim_config
from pc2d.sim.meshes import blob, box, concat, cylinder, pose
from pc2d.sim.world import build_world, make_centre_line


def test_primitives_are_closed_and_sized() -> None:
    b = box((1.0, 2.0, 3.0), (2.0, 4.0, 6.0), ID["car"], instance=7)
    assert b.num_triangles == 12 and np.all(b.instance == 7) and np.all(b.cls == ID["car"])
    np.testing.assert_allclose(b.vertices.min(0), [0, 0, 0])
    np.testing.assert_allclose(b.vertices.max(0), [2, 4, 6])
    edges = np.sort(np.concatenate([b.triangles[:, [0, 1]], b.triangles[:, [1, 2]], b.triangles[:, [2, 0]]]), 1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert np.all(counts == 2)  # every edge shared by two triangles: watertight
    s = blob((0, 0, 0), (1, 1, 1), ID["vegetation"])
    assert s.num_triangles == 80
    np.testing.assert_allclose(np.linalg.norm(s.vertices, axis=1), 1.0)
    c = cylinder((0, 0, 0), 0.5, 2.0, ID["pole"], segments=8)
    assert c.num_triangles == 2 * 8 + 2 * 6 and np.isclose(c.vertices[:, 2].max(), 2.0)
    m = concat([b, c])
    assert m.num_triangles == 40 and m.triangles.max() == len(m.vertices) - 1
    moved = b.transform(pose(10.0, 0.0, 0.0, yaw=np.pi / 2))
    np.testing.assert_allclose(moved.vertices.min(0), [6, 0, 0], atol=1e-12)


def test_centre_line_is_continuous_with_curves_and_hills() -> None:
    style = StyleConfig(curve_prob=0.5, hill_amplitude=1.0)
    path = make_centre_line(400.0, style, np.random.default_rng(1))
    step = np.linalg.norm(np.diff(path.xy, axis=0), axis=1)
    np.testing.assert_allclose(step, 1.0, atol=1e-9)
    assert (~path.straight).any() and path.straight.any()
    assert path.z[0] == 0 and np.abs(np.diff(path.z)).max() < 0.05  # gentle slopes (< 5 %)
    T = path.place(100.0, 2.0, yaw=np.pi / 2)
    left = np.array([-np.sin(path.heading[100]), np.cos(path.heading[100])])
    np.testing.assert_allclose(T[:2, 3], path.xy[100] + 2 * left, atol=1e-9)
    np.testing.assert_allclose(T[:2, 0] / np.linalg.norm(T[:2, 0]), left, atol=0.01)  # x axis turned to the left


def test_street_layout_has_every_kind_of_thing_and_styles_differ() -> None:
    sk = load_sim_config("semantickitti", None).style
    ns = load_sim_config("nuscenes", None).style
    worlds = {name: build_world(style, np.random.default_rng(5), duration=8.0) for name, style in
              (("sk", sk), ("ns", ns))}
    for w in worlds.values():
        present = set(np.unique(w.static.cls).tolist()) | {c for m in w.movers for c in np.unique(m.mesh.cls).tolist()}
        for name in ("road", "lane_marking", "sidewalk", "curb", "building", "pole", "traffic_sign", "car"):
            assert ID[name] in present, name
        assert w.movers and all(np.unique(m.mesh.instance).size == 1 for m in w.movers)
    assert 2 * worlds["ns"].street.half > 2 * worlds["sk"].street.half
    building_tris = {k: (w.static.cls == ID["building"]).sum() / w.path.length for k, w in worlds.items()}
    veg_tris = {k: (w.static.cls == ID["vegetation"]).sum() / w.path.length for k, w in worlds.items()}
    assert veg_tris["sk"] > veg_tris["ns"]
    assert building_tris["ns"] > 0 and building_tris["sk"] > 0


def test_each_sequence_name_has_its_own_world() -> None:
    from pc2d.sim.simulate import sequence_world

    cfg = load_sim_config("semantickitti", "tiny", ["num_scans=2"])
    alone = sequence_world(cfg, "08").static
    cfg.sequences = ["00", "01", "08"]
    again = sequence_world(cfg, "08").static
    other = sequence_world(cfg, "00").static
    assert np.array_equal(alone.vertices, again.vertices) and np.array_equal(alone.cls, again.cls)
    assert alone.vertices.shape != other.vertices.shape or not np.array_equal(alone.vertices, other.vertices)


VEHICLES = {ID[k] for k in ("car", "truck", "bus", "other_vehicle")}


def test_floor_vehicles_park_before_the_random_ones_and_no_mover_keeps_pace_beside_the_ego() -> None:
    """With one parking lane and random parked cars drawn along it, the ten floor trucks still all park (before,
    those that found no slot drove past in the oncoming lane); vehicles in the ego's direction in another lane
    overtake it or fall behind (>= 4 m/s apart) instead of keeping pace close to the sensor in every scan."""
    style = StyleConfig(parked_per_100m=12.0, parking_lane_prob=0.0, lanes=[4, 4], floor_parked={"truck": 10},
                        parked_mix={"car": 1.0}, moving_per_100m=10.0, moving_mix={"car": 1.0})
    for seed in range(3):
        w = build_world(style, np.random.default_rng(seed), duration=8.0)
        assert not any(ID["truck"] in m.mesh.cls for m in w.movers)
        assert np.unique(w.static.instance[w.static.cls == ID["truck"]]).size == 10
        beside = [m for m in w.movers if set(np.unique(m.mesh.cls).tolist()) & VEHICLES and m.speed > 0
                  and m.d != w.ego_d]
        assert beside and all(abs(m.speed - w.ego_speed) >= 4.0 or m.speed == 2.0 for m in beside)
