"""Putting sites into the store: validate, build the DSG snapshot, create or revise.

Shared by `POST /api/sites`, `seek serve --site FILE` and `seek demo`.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from mission.site import Site, check_site
from server.site_limits import SiteLimits, check_location_nodes, check_site_limits
from storage.repo import Store

log = logging.getLogger(__name__)


def dsg_of(site: Site, limits: SiteLimits | None = None) -> dict[str, Any]:
    """`SceneGraph.from_site(site).to_dict()`: the snapshot stored with a revision.

    With `limits`, the built graph's location nodes are counted against them (`put_site`
    checked the estimate before building); `SiteLimitError` when over.
    """
    from mission.scene_graph import SceneGraph

    graph = SceneGraph.from_site(site)
    if limits is not None:
        n = sum(1 for _, d in graph.graph.nodes(data=True) if d.get("layer") == "location")
        check_location_nodes(n, limits)
    return graph.to_dict()


def put_site(store: Store, site: Site, limits: SiteLimits | None = None) -> tuple[Any, bool]:
    """Store a validated site: a new site, or a new revision of the site with its name.

    Returns `(SitePublic, created)`; an upload identical to the current revision is a no-op.
    `limits`: refuse a site over them (`SiteLimitError`) before anything is stored.
    """
    doc = site.to_dict()
    if limits is not None:
        check_site_limits(doc, limits)
    existing = store.get_site_by_name(site.name)
    if existing is None:
        from storage.repo import ConflictError

        try:
            return store.create_site(site.name, doc, dsg=dsg_of(site, limits)), True
        except ConflictError:  # lost a race with another upload of the same name
            existing = store.get_site_by_name(site.name)
            if existing is None:
                raise
    current = store.get_revision(existing.id)
    if current is not None and current.site_json == doc:
        return existing, False
    store.add_revision(existing.id, doc, dsg=dsg_of(site, limits))
    return store.get_site(existing.id), False


def warnings_of(site: Site) -> list[str]:
    return [str(i) for i in check_site(site) if i.level == "warning"]


def load_site_files(
    store: Store,
    files: Iterable[str | os.PathLike[str] | Path],
    limits: SiteLimits | None = None,
) -> list[Any]:
    """Load site files ("demo" for the shipped office) into the store; raises `SiteError`
    (or `SiteLimitError` for a site over `limits`)."""
    from storage.files import load_site_named

    out = []
    for f in files:
        site = load_site_named(f)
        rec, created = put_site(store, site, limits)
        log.info("site %s (id %s) %s", site.name, rec.id, "created" if created else "up to date")
        out.append(rec)
    return out


def initial_belief(
    store: Store, rsn: Any, site_id: int, site: Site, target: str
) -> tuple[Any, str]:
    """The room belief the next mission on the site would start from, and its source.

    `storage.memory.next_prior`: the RSN prior of every room (from its label), carried over
    to the site's stored posterior for this class and raised where a remembered object of
    the class was seen. The missions use the same function.
    """
    from storage.memory import next_prior

    rooms = [r.id for r in site.rooms]
    labels = [r.label for r in site.rooms]
    prior_fn = (
        rsn.prior_factory(site.building_type) if hasattr(rsn, "prior_factory") else rsn.prior_fn
    )
    belief = next_prior(store, site_id, target, rooms, labels, prior_fn)
    stored = store.get_posterior(site_id, target)
    objects = store.list_objects(site_id, target)
    if not stored and not objects:
        return belief, "rsn prior"
    return belief, (
        f"rsn prior with site memory ({sum(1 for r in rooms if r in stored)} of {len(rooms)} "
        f"rooms with evidence, {len(objects)} remembered objects)"
    )
