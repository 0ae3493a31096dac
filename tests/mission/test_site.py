"""Site file validation: every refusal names the id and the problem."""

from __future__ import annotations

import copy
import json

import pytest

from mission.site import (
    MAX_JSON_DEPTH,
    SiteError,
    check_site,
    parse_site_text,
    site_from_dict,
    site_json_schema,
)
from tests.support import three_room_dict


def _errors(data: dict) -> list[str]:
    with pytest.raises(SiteError) as exc:
        site_from_dict(data)
    return [str(i) for i in exc.value.issues if i.level == "error"]


def test_valid_site_with_polygons_and_boxes() -> None:
    site = site_from_dict(three_room_dict())
    assert [r.id for r in site.rooms] == ["r-kitchen", "r-hall", "r-office"]
    assert site.room("r-hall").footprint().area == pytest.approx(8.0)
    assert check_site(site) == []


def test_duplicate_room_id_is_named() -> None:
    d = three_room_dict()
    d["rooms"][2]["id"] = "r-hall"
    errs = _errors(d)
    assert any("r-hall" in e and "duplicate" in e for e in errs)


def test_connection_to_unknown_room() -> None:
    d = three_room_dict()
    d["connections"][1]["rooms"] = ["r-hall", "r-nowhere"]
    errs = _errors(d)
    assert any("r-nowhere" in e and "unknown room" in e for e in errs)


def test_object_in_unknown_room() -> None:
    d = three_room_dict()
    d["objects"][0]["room"] = "r-attic"
    errs = _errors(d)
    assert any("fe-1" in e and "r-attic" in e for e in errs)


def test_room_without_geometry() -> None:
    d = three_room_dict()
    del d["rooms"][0]["polygon"]
    errs = _errors(d)
    assert any("r-kitchen" in e and "neither a polygon nor a box" in e for e in errs)


@pytest.mark.parametrize(
    ("polygon", "problem"),
    [
        ([[0, 0], [1, 0]], "at least 3"),
        ([[0, 0], [1, 0], [2, 0]], "zero area"),
        ([[0, 0], [2, 2], [2, 0], [0, 2]], "not simple"),
    ],
)
def test_bad_polygons(polygon: list, problem: str) -> None:
    d = three_room_dict()
    d["rooms"][0]["polygon"] = polygon
    errs = _errors(d)
    assert any("r-kitchen" in e and problem in e for e in errs), errs


def test_nan_and_infinity_refused() -> None:
    text = json.dumps(three_room_dict()).replace("[5.6, 0.3, 0.4]", "[NaN, 0.3, 0.4]")
    with pytest.raises(SiteError, match="non-finite"):
        parse_site_text(text)
    d = three_room_dict()
    d["rooms"][1]["center"] = [float("inf"), 2.0, 1.4]
    errs = _errors(d)
    assert any("r-hall" in e and "finite" in e for e in errs)


def test_empty_label_refused() -> None:
    d = three_room_dict()
    d["rooms"][2]["label"] = "   "
    errs = _errors(d)
    assert any("r-office" in e and "empty" in e for e in errs)


def test_unreachable_rooms_named() -> None:
    d = three_room_dict()
    d["connections"] = d["connections"][:1]
    errs = _errors(d)
    assert any("not reachable" in e and "r-office" in e for e in errs)


def test_object_outside_its_room_is_a_warning() -> None:
    d = three_room_dict()
    d["objects"][0]["position"] = [12.0, 2.0, 0.4]
    site = site_from_dict(d)
    issues = check_site(site)
    assert [i.level for i in issues] == ["warning"]
    assert "fe-1" in issues[0].where


def test_too_deep_json_refused() -> None:
    text = "[" * (MAX_JSON_DEPTH + 5) + "]" * (MAX_JSON_DEPTH + 5)
    with pytest.raises(SiteError, match="nested"):
        parse_site_text(text)


def test_unknown_field_and_wrong_schema_refused() -> None:
    d = copy.deepcopy(three_room_dict())
    d["schema"] = "seek.site/v0"
    assert _errors(d)
    d = three_room_dict()
    d["rooms"][0]["colour"] = "red"
    errs = _errors(d)
    assert any("colour" in e for e in errs)


def test_overlapping_boxes_on_two_floors() -> None:
    d = {
        "schema": "seek.site/v1",
        "name": "two floors",
        "floors": [{"id": "F1", "elevation": 0.0}, {"id": "F2", "elevation": 3.0}],
        "rooms": [
            {"id": "a", "label": "hall", "floor": "F1", "center": [2, 2, 1.4], "size": [4, 4, 2.8]},
            {
                "id": "b",
                "label": "office",
                "floor": "F1",
                "center": [5, 2, 1.4],
                "size": [4, 4, 2.8],
            },
            {"id": "c", "label": "lab", "floor": "F2", "center": [2, 2, 4.4], "size": [4, 4, 2.8]},
        ],
        "connections": [{"rooms": ["a", "b"]}, {"rooms": ["a", "c"], "length": 6.0}],
    }
    site = site_from_dict(d)
    assert site.floor_of(site.room("c")).elevation == 3.0


def test_schema_is_json_schema() -> None:
    schema = site_json_schema()
    assert schema["title"] == "seek.site/v1"
    assert "rooms" in schema["properties"]


def test_building_type_is_optional_free_text_normalised() -> None:
    base = three_room_dict()
    plain = site_from_dict(base)
    assert plain.building_type is None and plain.building_kind() == "unknown"
    assert "building_type" not in plain.to_dict()
    wh = site_from_dict({**base, "building_type": "Warehouse (cold store)"})
    assert wh.building_kind() == "industrial"
    assert wh.to_dict()["building_type"] == "Warehouse (cold store)"
    assert site_from_dict(json.loads(wh.to_json())).building_type == "Warehouse (cold store)"
    assert "building_type" in site_json_schema()["properties"]
    for bad in ("  ", 3):
        assert any("building_type" in e for e in _errors({**base, "building_type": bad}))


# ---- issue 14: every problem at once, and the silent ones caught -------------------------


def test_a_shape_error_does_not_hide_a_connection_to_a_missing_room() -> None:
    d = three_room_dict()
    del d["rooms"][1]["label"]
    d["connections"][1]["rooms"] = ["r-hall", "r-attic"]
    d["objects"][0]["room"] = "r-cellar"
    errs = _errors(d)
    assert any("label" in e and "r-hall" in e for e in errs)
    assert any("unknown room 'r-attic'" in e for e in errs)
    assert any("unknown room 'r-cellar'" in e for e in errs)


def test_non_finite_number_names_its_room_line_and_column() -> None:
    text = json.dumps(three_room_dict(), indent=1)
    text = text.replace('"center": [\n    8.0', '"center": [\n    NaN', 1)
    assert "NaN" in text
    with pytest.raises(SiteError) as exc:
        parse_site_text(text)
    (issue,) = exc.value.issues
    line = next(k for k, t in enumerate(text.splitlines(), 1) if "NaN" in t)
    assert "rooms[1] (id 'r-hall').center[0]" in issue.where
    assert f"line {line}, column 5" in issue.where and "NaN" in issue.message


def test_a_door_far_from_its_rooms_is_a_warning() -> None:
    d = three_room_dict()
    d["connections"][0]["position"] = [26.0, 2.0]  # 20 m east of the kitchen-hall wall
    warnings = [str(i) for i in check_site(site_from_dict(d)) if i.level == "warning"]
    assert any("door position [26.0, 2.0]" in w and "'r-kitchen'" in w for w in warnings)
    assert not [i for i in check_site(site_from_dict(three_room_dict())) if i.level == "warning"]


def test_overlapping_rooms_on_one_floor_are_a_warning() -> None:
    d = three_room_dict()
    d["rooms"].append(
        {"id": "r-dup", "label": "store", "polygon": [[1, 0], [5, 0], [5, 4], [1, 4]]}
    )
    d["connections"].append({"rooms": ["r-dup", "r-kitchen"]})
    warnings = [str(i) for i in check_site(site_from_dict(d)) if i.level == "warning"]
    assert any("overlaps" in w and "'r-dup'" in w and "'r-kitchen'" in w for w in warnings)
