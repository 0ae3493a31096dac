"""Targets and rooms as the operator writes them, resolved for one site (CLI and API).

`resolve_target(site, text)` resolves a typed target over the site's detector vocabulary
(the simulated camera's class list, `sim.camera.detector_vocabulary`) with the shared
resolver (`storage.vocabulary_store`); `resolve_room(site, text)` accepts a room id or a
room's name (`mission.vocabulary.resolve_room`). Errors are the domain's
(`AmbiguousTarget`, `UnknownClass`, `UnknownRoom`); routes turn them into 422s.
"""

from __future__ import annotations

from mission.site import Site
from mission.vocabulary import TargetResolution, TargetResolver, UnknownRoom
from mission.vocabulary import resolve_room as _resolve_room


def site_resolver(site: Site) -> TargetResolver:
    """The shared resolver plus the site's detector vocabulary."""
    from sim.camera import CameraParams, detector_vocabulary
    from storage.vocabulary_store import resolver_for

    return resolver_for(detector_vocabulary((o.label for o in site.objects), CameraParams()))


def resolve_target(site: Site, text: str, target_class: str | None = None) -> TargetResolution:
    """`text` resolved for `site`; raises `AmbiguousTarget` unless `target_class` says which."""
    return site_resolver(site).require(text, target_class)


def resolve_room(site: Site, text: str, what: str = "room", encoder: bool = True) -> str:
    """A room id from an id or a name; `UnknownRoom` (with "did you mean") otherwise.

    `encoder` False matches by words only (ids, labels, room synonyms, typos) and never
    loads the text encoder: the CLI refuses a bad room at once."""
    rooms = [(r.id, r.label) for r in site.rooms]
    if text.strip() in {rid for rid, _ in rooms}:
        return text.strip()  # an exact id, as `_resolve_room` answers it, without the encoder
    embed = None
    if encoder:
        from storage.vocabulary_store import load_embed

        embed = load_embed()
    r = _resolve_room(text, rooms, embed)
    if r.room is None:
        raise UnknownRoom(r, what)
    return r.room
