"""The mapping tables equal T1-T6 of the authors' converter row by row; lookups, errors, palettes."""

import re
from pathlib import Path

import numpy as np
import pytest

from pc2d.errors import ConfigError, DataError
from pc2d.taxonomy import get_mapping, get_raw_system, get_system

TABLES = Path(__file__).parent / "data" / "official_tables.md"
# (table, raw system, [(target system, id column, name column)])
CASES = {
    "T1": ("semantickitti", [("common10", 2, 3), ("uda", 4, 5)]),
    "T2": ("nuscenes", [("common10", 2, 3), ("uda", 4, 5)]),
    "T3": ("semantickitti", [("sk19", 2, 3)]),
    "T4": ("synlidar", [("sk19", 2, 3)]),
    "T5": ("semantickitti", [("rare", 2, 3)]),
    "T6": ("synlidar", [("dglss", 2, 3)]),
}
# the official names that pc2d spells differently
SAME_NAME = {"walkable": "terrain"}


def _rows(table: str) -> list[list[str]]:
    text = TABLES.read_text()
    section = text.split(f"#### {table}.")[1].split("####")[0]
    rows = [[c.strip() for c in line.strip().strip("|").split("|")] for line in section.splitlines()
            if re.match(r"\|\s*\d", line)]
    assert rows
    return rows


def _norm(name: str) -> str:
    name = SAME_NAME.get(name, name)
    return re.sub(r"[^a-z]", "", name.lower())


@pytest.mark.parametrize("table", sorted(CASES))
def test_mapping_equals_official_table_row_by_row(table: str) -> None:
    raw_name, targets = CASES[table]
    raw = get_raw_system(raw_name)
    rows = _rows(table)
    assert [int(r[0]) for r in rows] == raw.ids.tolist()  # every raw id, none more
    for target, id_col, name_col in targets:
        mapping, system = get_mapping(raw_name, target), get_system(target)
        for r in rows:
            raw_id, expected = int(r[0]), int(r[id_col])
            assert raw.names[raw_id] == r[1]
            assert mapping.lut[raw_id] == expected, (table, target, r)
            assert _norm(system.classes[expected]) == _norm(r[name_col]), (table, target, r)


def test_surprises_of_common10() -> None:
    sk, ns = get_mapping("semantickitti", "common10"), get_mapping("nuscenes", "dglss")
    assert sk(np.array([31, 32, 253, 255, 49])).tolist() == [0, 0, 0, 0, 0]  # riders, other-ground -> ignore
    assert ns(np.array([22, 19, 20])).tolist() == [5, 0, 0]  # trailer -> other-vehicle, emergency -> ignore


def test_ns16_is_the_devkit_challenge_mapping() -> None:
    from nuscenes.eval.lidarseg.utils import LidarsegClassMapper

    class _Nusc:  # the mapper only reads the category table
        category = [{"name": n, "index": i} for i, n in get_raw_system("nuscenes").names.items()]
        lidarseg_name2idx_mapping = {n: i for i, n in get_raw_system("nuscenes").names.items()}

    mapper = LidarsegClassMapper(_Nusc())
    expected = np.array([mapper.coarse_name_2_coarse_idx_mapping[mapper.fine_name_2_coarse_name_mapping[n]]
                         for n in get_raw_system("nuscenes").names.values()])
    assert get_mapping("nuscenes", "ns16").lut.tolist() == expected.tolist()
    assert get_system("ns16").classes[1:] == [n for n, i in sorted(mapper.coarse_name_2_coarse_idx_mapping.items(),
                                                                   key=lambda kv: kv[1]) if i > 0]


def test_target_systems() -> None:
    c = get_system("dglss")
    assert c.name == "common10" and c.num_classes == 11
    assert c.classes == ["background", "car", "bicycle", "motorcycle", "truck", "other-vehicle", "pedestrian",
                         "drivable-surface", "sidewalk", "terrain", "vegetation"]
    assert get_system("sk19").num_classes == 20 and get_system("ns16").num_classes == 17
    assert get_system("rare").classes == ["background", "traffic_sign", "road_marking"]
    with pytest.raises(ConfigError, match="unknown class system 'sk20'"):
        get_system("sk20")
    with pytest.raises(ConfigError, match="no mapping from nuscenes to sk19"):
        get_mapping("nuscenes", "sk19")


def test_lookup_unknown_ids_error_or_ignore() -> None:
    m = get_mapping("semantickitti", "common10")
    assert m.lut.dtype == np.int64 and len(m.lut) == 260 and m.lut[2] == -1
    assert m(np.array([0, 10, 252, 72, 60], dtype=np.uint32)).tolist() == [0, 1, 1, 9, 7]
    with pytest.raises(DataError, match=r"scan\.label: 3 labels have ids unknown to semantickitti: 2, 300"):
        m(np.array([10, 2, 300, 2]), path="scan.label")
    assert m(np.array([10, 2, 300]), unknown="ignore").tolist() == [1, 0, 0]


@pytest.mark.parametrize("raw,target", [("semantickitti", "common10"), ("semantickitti", "uda"),
                                        ("semantickitti", "sk19"), ("semantickitti", "rare"),
                                        ("nuscenes", "common10"), ("nuscenes", "uda"), ("nuscenes", "ns16"),
                                        ("synlidar", "common10"), ("synlidar", "sk19")])
def test_inverse_maps_back_to_each_class(raw: str, target: str) -> None:
    m = get_mapping(raw, target)
    assert m.inverse[0] == get_raw_system(raw).unlabelled_id == 0
    assert m.lut[m.inverse].tolist() == list(range(get_system(target).num_classes))


def test_inverse_prefers_the_namesake() -> None:
    assert get_mapping("semantickitti", "sk19").inverse[5] == 20  # other_vehicle -> other-vehicle, not bus
    assert get_mapping("semantickitti", "common10").inverse.tolist() == [0, 10, 11, 15, 18, 20, 30, 40, 48, 72, 70]


def test_palettes() -> None:
    sk = get_raw_system("semantickitti")
    assert sk.palette[10] == (100, 150, 245)  # car: semantic-kitti.yaml BGR [245, 150, 100] -> RGB
    assert sk.palette[40] == (255, 0, 255)
    assert get_raw_system("nuscenes").palette[17] == (255, 158, 0)  # the devkit's vehicle.car
    for name in ("common10", "uda", "sk19", "ns16", "rare"):
        p = get_system(name).palette
        assert p.dtype == np.uint8 and p.shape == (get_system(name).num_classes, 3)
        assert p[0].tolist() == [0, 0, 0]
    assert get_system("common10").palette[1].tolist() == [100, 150, 245]
    assert get_raw_system("synlidar").palette[2] == tuple(get_system("sk19").palette[4])  # pick-up as truck
    assert sk.colors(np.array([10, 5, 999])).tolist() == [[100, 150, 245], [0, 0, 0], [0, 0, 0]]


def test_cityscapes_classes_map_as_the_semantickitti_classes_they_match() -> None:
    cs, sk = get_raw_system("cityscapes"), get_raw_system("semantickitti")
    assert cs.ids.tolist() == list(range(19)) and cs.names[6] == "traffic-light" and cs.names[18] == "bicycle"
    c10 = get_mapping("cityscapes", "common10")
    # road, sidewalk, building, wall, sky, person, rider, truck, train, motorcycle
    ids = np.array([0, 1, 2, 3, 10, 11, 12, 14, 16, 17])
    assert c10(ids).tolist() == [7, 8, 0, 0, 0, 6, 0, 4, 5, 3]
    assert get_mapping("cityscapes", "sk19")(ids).tolist() == [9, 11, 13, 0, 0, 6, 7, 4, 5, 3]
    assert get_mapping("cityscapes", "uda")(ids).tolist() == [7, 8, 11, 11, 0, 6, 2, 4, 5, 3]
    match = {"wall": "other-structure", "traffic-light": "other-object", "rider": "bicyclist", "train": "on-rails"}
    sk_ids = {name: i for i, name in sk.names.items()}
    for target in cs.targets:
        ours, theirs = get_mapping("cityscapes", target).lut, get_mapping("semantickitti", target).lut
        for i, name in cs.names.items():
            assert ours[i] == (0 if name == "sky" else theirs[sk_ids[match.get(name, name)]]), (name, target)
