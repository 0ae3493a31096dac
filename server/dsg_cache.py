"""The scene graph of each site revision, built once and cached (database and memory).

A revision's DSG is built when the revision is stored (`server.sites.put_site` saves its
snapshot with it) and never again: a revision never changes. `DsgCache` keeps the snapshots
it has read in memory (a few, least recently used first out):

- `snapshot(site_id, revision)`: the stored `SceneGraph.to_dict()` of the revision (built and
  saved once when an old database lacks it);
- `graph(site_id, revision)`: a fresh `SceneGraph` from it, for a mission to own (missions
  add objects to their graph, so each gets its own; `from_dict` does no sampling);
- `remembered_json(site_id)`: `GET /api/sites/{id}/dsg` as JSON bytes, the current
  revision's graph with the objects the site remembers, rebuilt only when the revision or
  the site's object nodes changed (`MemoryRepo.objects_stamp`).
"""

from __future__ import annotations

import json
import threading
from collections import OrderedDict
from typing import Any

from storage.database import NotFoundError


class DsgCache:
    """Per-process cache of DSG snapshots; shared by threads."""

    def __init__(self, store: Any, max_snapshots: int = 8, max_documents: int = 16) -> None:
        self._store = store
        self._snapshots: OrderedDict[tuple[int, int], dict[str, Any]] = OrderedDict()
        self._documents: OrderedDict[tuple[int, int, Any], bytes] = OrderedDict()
        self._max_snapshots = max_snapshots
        self._max_documents = max_documents
        self._lock = threading.Lock()
        self.builds = 0
        """Scene graphs built from a site file by this cache (old databases only)."""
        self.documents_built = 0
        """`remembered_json` documents assembled (a cache miss each)."""

    def snapshot(self, site_id: int, revision: int) -> dict[str, Any]:
        key = (site_id, revision)
        with self._lock:
            hit = self._snapshots.get(key)
            if hit is not None:
                self._snapshots.move_to_end(key)
                return hit
        snap = self._store.dsg_of_revision(site_id, revision)
        if snap is not None:
            graph = snap.graph
        else:
            from mission.site import site_from_dict
            from server.sites import dsg_of

            rev = self._store.get_revision(site_id, revision)
            if rev is None:
                raise NotFoundError(f"site {site_id} has no revision {revision}")
            graph = dsg_of(site_from_dict(rev.site_json))
            self.builds += 1
            self._store.save_dsg(site_id, graph, revision_number=revision)
        with self._lock:
            self._snapshots[key] = graph
            while len(self._snapshots) > self._max_snapshots:
                self._snapshots.popitem(last=False)
        return graph

    def graph(self, site_id: int, revision: int, should_stop: Any = None) -> Any:
        """A `SceneGraph` of the revision that the caller owns. `should_stop`: a mission's
        cancel check, polled while the graph is restored (`PlanningStopped` when True)."""
        from mission.scene_graph import SceneGraph

        return SceneGraph.from_dict(self.snapshot(site_id, revision), should_stop)

    def remembered_json(self, site_id: int) -> bytes:
        """The current revision's DSG with every remembered object node, as JSON bytes."""
        rec = self._store.get_site(site_id)
        if rec is None:
            raise NotFoundError(f"site {site_id} not found")
        key = (site_id, int(rec.current_revision), self._store.objects_stamp(site_id))
        with self._lock:
            hit = self._documents.get(key)
            if hit is not None:
                self._documents.move_to_end(key)
                return hit
        graph = self.graph(site_id, int(rec.current_revision))
        for o in self._store.list_objects(site_id):
            graph.add_object(
                o.object_id,
                o.label,
                (o.x, o.y, o.z),
                confidence=o.confidence,
                first_seen=o.first_seen.isoformat(),
                last_seen=o.last_seen.isoformat(),
                times_seen=o.times_seen,
                remembered=True,
            )
        self.documents_built += 1
        body = json.dumps(graph.to_dict(), separators=(",", ":")).encode("utf-8")
        with self._lock:
            self._documents[key] = body
            while len(self._documents) > self._max_documents:
                self._documents.popitem(last=False)
        return body
