"""Site files on disk: loading, errors, and the shipped demo office."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import pytest

from mission.scene_graph import SceneGraph
from mission.site import SiteError, check_site
from storage.files import SITES_DIR, load_site, load_site_named, resolve_site


def test_resolve_demo_names() -> None:
    assert resolve_site("demo") == SITES_DIR / "demo-office.json"
    assert resolve_site("demo-office") == SITES_DIR / "demo-office.json"


def test_resolve_path_and_unknown(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    f = tmp_path / "x.json"
    f.write_text("{}")
    assert resolve_site(f) == f
    assert resolve_site(str(f)) == f
    with pytest.raises(SiteError, match="not a shipped site name"):
        resolve_site("nope-office")
    # a real file named like an alias in the working directory wins
    monkeypatch.chdir(tmp_path)
    (tmp_path / "demo").write_text("{}")
    assert resolve_site("demo") == Path("demo")


def test_load_site_errors(tmp_path: Path) -> None:
    with pytest.raises(SiteError, match="no such file"):
        load_site(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(SiteError, match="not valid JSON"):
        load_site(bad)


def test_demo_office_is_the_papers_office() -> None:
    site = load_site_named("demo")
    assert len(site.rooms) == 21
    assert check_site(site) == [], "no errors or warnings"
    labels = {r.label.lower() for r in site.rooms}
    for needed in (
        "kitchen",
        "reception",
        "battery charging room",
        "ppe storage",
        "server room",
        "printer room",
    ):
        assert needed in labels
    assert sum("corridor" in lab for lab in labels) >= 2
    assert sum("office" in lab for lab in labels) >= 3
    assert sum("meeting" in lab for lab in labels) >= 2
    assert sum("restroom" in lab for lab in labels) >= 2
    counts = Counter(o.label for o in site.objects)
    fe_rooms = {site.room(o.room).label for o in site.objects if o.label == "fire extinguisher"}
    assert fe_rooms == {"Kitchen", "Battery Charging Room", "Reception"}
    assert counts["coffee mug"] >= 3
    assert len(counts) - 2 >= 12, "a dozen other inspection targets"


def test_demo_office_doors_on_walls_and_connected() -> None:
    site = load_site_named("demo")
    for c in site.connections:
        assert c.position is not None
        a, b = (site.room(r).footprint() for r in c.rooms)
        from shapely.geometry import Point

        pt = Point(c.position)
        assert a.boundary.distance(pt) < 1e-6 and b.boundary.distance(pt) < 1e-6, c
    g = SceneGraph.from_site(site)
    costs = g.room_costs()
    import numpy as np

    assert np.isfinite(costs.travel).all()
    # every non-corridor room opens onto a corridor or another room through a door
    corridors = {r.id for r in site.rooms if "Corridor" in r.label}
    for r in site.rooms:
        if r.id in corridors:
            continue
        assert any(r.id in c.rooms for c in site.connections)


def test_demo_file_is_canonical_json() -> None:
    """The shipped file is byte for byte its canonical form (1-space indent, newline) and
    parses to a site that serialises back to the same data: no field is lost or added."""
    text = (SITES_DIR / "demo-office.json").read_text()
    data = json.loads(text)
    assert text == json.dumps(data, indent=1) + "\n"
    assert data["schema"] == "seek.site/v1" and data["name"] == "demo-office"
    from mission.site import parse_site_text

    assert parse_site_text(text).to_dict() == data
