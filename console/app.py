"""Console app: the viser server wired to the mission server's REST API and event stream.

`run_console(server_url, token, port)` starts a viser server (its own threads) and the
console's poller, and returns a `ConsoleHandle` with the URL and `stop()`. It works in
the same process as the mission server (`seek demo`, the tests) or on another machine
(`seek console`), because it talks to the server only through `console.client`.

Every browser tab gets its own `Session` (viser's per-client GUI and scene handles): its
own target box, picker, camera, watched mission, stream and replay, so nothing typed or
watched in one tab shows in another. Threads: viser runs GUI callbacks on its pool; one
`EventStream` thread per tab follows its mission; one poller thread refreshes health,
sites and the mission list every `poll_s` seconds for all tabs; one draw thread draws
what changed in each tab; one replay thread per playing tab. A tab's state changes under
its `Session.lock`.
"""

from __future__ import annotations

import contextlib
import logging
import math
import sys
import threading
import time
import uuid
from collections import deque
from dataclasses import dataclass, field
from typing import Any

from console.client import EventStream, ServerClient, ServerError, StreamState
from console.gui import ConsoleGui, camera_html, stream_html
from console.scene import (
    SceneView,
    ScreenCamera,
    SiteLayout,
    building_meshes,
    dsg_objects,
    fit_camera,
    layout_from_site,
    site_doc,
)
from console.state import TERMINAL_STATUSES, EventError, MissionView

log = logging.getLogger(__name__)

STATUS_EVERY_S = 1.0  # text panels on pose-only changes: each is a re-render in the page
MIN_DRAW_GAP_S = 0.02
RSN_RETRY_S = 10.0
# A new tab gets its building, then (this long after) its GUI panel. The page applies
# scene messages at its next frame and GUI messages at once when nothing is queued before
# them; a panel arriving with the building is rendered in the same task (React, a few
# hundred ms on software WebGL at load 8-10) and the building's first frame waits for it.
# The page's frame interval when loaded is 100-300 ms. Measured (`seek bench console`
# and a page-load probe at load 6-11): the building's frame came 245-500 ms after the
# first frame with the panel deferred, 400-1300 ms without.
PANEL_AFTER_BUILDING_S = 0.35
# How long a tab's set-up waits for the building its socket-open hook is still sending.
EARLY_SCENE_WAIT_S = 5.0
TAB_TIMES_KEPT = 100


@dataclass
class EarlyScene:
    """A tab's scene, made when its WebSocket opens, before viser has a ClientHandle for
    it (viser 1.1.1 makes that handle, and calls `on_client_connect`, only after the
    page's first camera message: 100-350 ms later on software WebGL). The building is
    sent through it at once; the tab's `Session` takes it over."""

    handle: Any  # a viser ClientHandle of the tab's connection (scene and atomic only)
    scene: SceneView | None = None
    prebuilt: tuple[str, list[Any] | None] | None = None
    sent_at: float | None = None  # time.monotonic() when the building was sent
    ready: threading.Event = field(default_factory=threading.Event)


class Console:
    """One operator console: the server client, the shared poller and one `Session` per
    browser tab (its own GUI, scene, camera, mission view and stream)."""

    def __init__(
        self,
        server_url: str,
        token: str | None,
        port: int = 8080,
        host: str = "127.0.0.1",
        poll_s: float = 2.0,
        transport: str = "ws",
    ):
        import viser

        self.client = ServerClient(server_url, token)
        self.server_url = server_url
        self.poll_s = poll_s
        self.transport = transport if transport in ("ws", "sse") else "ws"
        self.lock = threading.RLock()
        # viser prints its URL box on stdout whatever `verbose` says; stdout is for results.
        with contextlib.redirect_stdout(sys.stderr):
            self.viser = viser.ViserServer(
                host=host, port=port, label="SEEK console", verbose=False
            )
        self.sessions: dict[int | None, Session] = {}
        self.missions: list[dict[str, Any]] = []
        self.sites: list[dict[str, Any]] = []
        self.connected = False
        self.server_detail = ""
        self.error = ""
        self._sites: dict[str, tuple[SiteLayout, list[Any]]] = {}
        self._layouts: dict[str, SiteLayout] = {}
        self._rsn_objects: list[str] | None = None
        self._rsn_asked_at = -RSN_RETRY_S
        self.pose_draw_lag_s: deque[float] = deque(maxlen=2000)
        self.pose_trace: deque[list[Any]] = deque(maxlen=5000)
        """Per pose event received: [mission id, seq, published t, received t, handed to
        viser t or None] (epoch seconds; `seek bench console` reads it)."""
        self._draw_wake = threading.Event()
        self._stop = threading.Event()
        self._drawer = threading.Thread(
            target=self._draw_loop, name="seek-console-draw", daemon=True
        )
        self._poller = threading.Thread(
            target=self._poll_loop, name="seek-console-poll", daemon=True
        )
        self._early: dict[int, EarlyScene] = {}
        self.tab_times: dict[int, dict[str, float]] = {}
        """Per tab (client id), epoch seconds of its set-up: `socket_open`,
        `building_sent`, `connect` (viser's on_client_connect), `panel_sent` (for
        `seek bench console`; the last TAB_TIMES_KEPT tabs)."""
        # The tab's building as soon as its socket opens (see `EarlyScene`): viser's
        # connection-level hooks run at socket open; its `on_client_connect` later.
        ws = self.viser._websock_server
        ws.on_client_connect(self._socket_opened)
        ws.on_client_disconnect(self._socket_closed)
        self.viser.on_client_connect(self._connect)
        self.viser.on_client_disconnect(self._disconnect)

    # --- life cycle -------------------------------------------------------------------
    @property
    def port(self) -> int:
        return self.viser.get_port()

    def start(self) -> Console:
        self._poller.start()
        self._drawer.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        for s in list(self.sessions.values()):
            s.close()
        self._draw_wake.set()
        for thread in (self._poller, self._drawer):
            if thread.is_alive():
                thread.join(timeout=5.0)
        with contextlib.redirect_stdout(sys.stderr):
            self.viser.stop()
        self.client.close()

    async def _socket_opened(self, conn: Any) -> None:
        """A page's WebSocket opened (on viser's event loop: hand the work to a thread)."""
        import viser

        try:
            self.tab_time(int(conn.client_id), "socket_open")
            early = EarlyScene(viser.ClientHandle(conn, server=self.viser))
            with self.lock:
                self._early[int(conn.client_id)] = early
            threading.Thread(
                target=self._send_early_building,
                args=(early,),
                name="seek-console-early",
                daemon=True,
            ).start()
        except Exception:  # noqa: BLE001 - raised here, it would close the tab's socket
            log.exception("could not prepare a new tab's scene early")

    def _send_early_building(self, early: EarlyScene) -> None:
        try:
            h = early.handle
            scene = SceneView(h.scene, h.atomic, flush=h.flush)
            site_id = self.preferred_site() if self.connected else None
            layout = self.cached_layout(site_id) if site_id is not None else None
            if site_id is not None and layout is not None:
                objects = self.cached_objects(site_id)
                # In one batch: the page takes the building and its labels in one frame
                # (its start-up tasks would otherwise split them over two).
                with h.atomic():
                    scene.build(layout, objects or [])
                self.tab_time(int(h.client_id), "building_sent")
                early.prebuilt = (site_id, objects)
                early.sent_at = time.monotonic()
            early.scene = scene
        except Exception:  # noqa: BLE001 - the tab's Session builds it again
            log.exception("could not send a new tab its building early")
        finally:
            early.ready.set()

    def tab_time(self, client_id: int | None, what: str) -> None:
        if client_id is None:
            return
        with self.lock:
            times = self.tab_times.setdefault(client_id, {})
            times.setdefault(what, time.time())
            while len(self.tab_times) > TAB_TIMES_KEPT:
                self.tab_times.pop(next(iter(self.tab_times)))

    async def _socket_closed(self, conn: Any) -> None:
        with self.lock:
            self._early.pop(int(conn.client_id), None)

    def _take_early(self, client_id: int) -> EarlyScene | None:
        with self.lock:
            early = self._early.pop(client_id, None)
        if early is None or not early.ready.wait(EARLY_SCENE_WAIT_S) or early.scene is None:
            return None
        return early

    def _connect(self, client: Any) -> None:
        self.tab_time(int(client.client_id), "connect")
        try:
            self.add_session(client)
        except Exception:  # noqa: BLE001 - one tab failing must not take the console down
            log.exception("could not set up a console tab")

    def _disconnect(self, client: Any) -> None:
        with self.lock:
            s = self.sessions.pop(int(client.client_id), None)
        if s is not None:
            s.close()

    def add_session(self, client: Any = None) -> Session:
        """A tab's session (`client` a viser ClientHandle). Without one, a session on the
        server scope (seen by tabs that have none of their own: scripts and tests)."""
        key = None if client is None else int(client.client_id)
        with self.lock:
            if key in self.sessions:
                return self.sessions[key]
        early = self._take_early(key) if key is not None else None
        s = Session(self, client, early)
        with self.lock:
            self.sessions[key] = s
        s.refresh_all()
        return s

    def session(self) -> Session:
        """The only session, or the server-scope one (scripted use, tests)."""
        with self.lock:
            if len(self.sessions) == 1:
                return next(iter(self.sessions.values()))
        return self.add_session(None)

    # --- polling: health, sites, missions ---------------------------------------------
    def _poll_loop(self) -> None:
        while not self._stop.is_set():
            self.poll_once()
            self._stop.wait(self.poll_s)

    def poll_once(self) -> None:
        try:
            if not self.connected:
                self.client.health()
                self.connected = True
                self.server_detail = ""
                self._rsn_objects = None
                self._rsn_asked_at = -RSN_RETRY_S
                self.sites = self.client.sites()
                self.error = ""
                for s in self._each():
                    s.refresh_connection()
                    s.on_sites()
                self._prefetch_site()
            self.missions = self.client.missions()
            self._refresh_suggestions()
            for s in self._each():
                s.gui.set_missions(self.missions)
        except ServerError as exc:
            if exc.status == 0:
                if self.connected or not self.server_detail:
                    self.connected = False
                    self.server_detail = str(exc)
                    for s in self._each():
                        s.refresh_connection()
            else:
                self.error = f"**error:** {exc}"
                for s in self._each():
                    s.message(self.error)
        except Exception:  # noqa: BLE001 - keep polling whatever happens
            log.exception("console poll failed")

    def preferred_site(self) -> str | None:
        """The site a new tab shows first: the demo office if the server has it."""
        ids = [str(s["id"]) for s in self.sites]
        demo = [str(s["id"]) for s in self.sites if "demo" in str(s.get("name", "")).lower()]
        return (demo or ids or [None])[0]

    def _prefetch_site(self) -> None:
        """Fetch the first site and build its meshes before any tab asks (a tab's first
        frame then waits only for viser to send them)."""
        site_id = self.preferred_site()
        if site_id is None:
            return
        try:
            building_meshes(self.site_layout(site_id))
            self.site_data(site_id)  # and its remembered objects (the server builds its DSG)
        except ServerError as exc:
            log.warning("could not prefetch site %s: %s", site_id, exc)

    def _each(self) -> list[Session]:
        with self.lock:
            return list(self.sessions.values())

    def site_layout(self, site_id: str) -> SiteLayout:
        """A site's layout (cached), without waiting for its scene graph's objects."""
        with self.lock:
            hit = self._sites.get(site_id)
            layout = self._layouts.get(site_id) if hit is None else hit[0]
        if layout is None:
            layout = layout_from_site(site_doc(self.client.site(site_id)))
            with self.lock:
                layout = self._layouts.setdefault(site_id, layout)
        return layout

    def cached_layout(self, site_id: str) -> SiteLayout | None:
        with self.lock:
            hit = self._sites.get(site_id)
            return hit[0] if hit is not None else self._layouts.get(site_id)

    def cached_objects(self, site_id: str) -> list[Any] | None:
        with self.lock:
            hit = self._sites.get(site_id)
        return None if hit is None else hit[1]

    def site_data(self, site_id: str, refresh: bool = False) -> tuple[SiteLayout, list[Any]]:
        """A site's layout and remembered objects (cached; `refresh` re-reads the objects)."""
        with self.lock:
            hit = self._sites.get(site_id)
        if hit is not None and not refresh:
            return hit
        layout = self.site_layout(site_id)
        objects: list[Any] = []
        try:
            objects = dsg_objects(self.client.dsg(site_id))
        except ServerError as exc:
            log.warning("no DSG for site %s: %s", site_id, exc)
        with self.lock:
            self._sites[site_id] = (layout, objects)
        return layout, objects

    def known_labels(self, remembered: list[str]) -> list[str]:
        """Target suggestions: the RSN's known objects when the server lists them, else
        the site's remembered objects and earlier missions' targets."""
        known = list(self._rsn_objects or []) or (
            remembered + [str(m.get("target", "")) for m in self.missions]
        )
        return sorted({k for k in known if k})

    def _refresh_suggestions(self) -> None:
        now = time.monotonic()
        if not self._rsn_objects and now - self._rsn_asked_at >= RSN_RETRY_S:
            # 503 while the server is still loading the RSN: ask again later.
            self._rsn_asked_at = now
            try:
                self._rsn_objects = self.client.known_objects()
            except ServerError:
                self._rsn_objects = []
        for s in self._each():
            s.refresh_suggestions()

    def set_token(self, token: str) -> None:
        self.client.set_token(token)
        self.connected = False
        self.poll_once()

    # --- drawing ----------------------------------------------------------------------
    def wake(self) -> None:
        self._draw_wake.set()

    def _draw_loop(self) -> None:
        """Draw what changed in every tab. The server may send poses faster than a
        browser renders them (30 Hz at pace 3) and viser would queue every one, so only
        the latest state is drawn; a pose is drawn as soon as it arrives unless the
        previous draw was less than MIN_DRAW_GAP_S ago."""
        while not self._stop.is_set():
            if not self._draw_wake.wait(0.5):
                continue
            self._draw_wake.clear()
            for s in self._each():
                try:
                    s.draw_pending()
                except Exception:  # noqa: BLE001 - the view must keep drawing
                    log.exception("console draw failed")
            self._stop.wait(MIN_DRAW_GAP_S)


class Session:
    """One browser tab: its GUI, scene, camera, watched mission, stream and replay."""

    def __init__(self, console: Console, client: Any = None, early: EarlyScene | None = None):
        self.console = console
        self.client = client
        api = console.client
        self.api = api
        self.lock = threading.RLock()
        gui_api = client.gui if client is not None else console.viser.gui
        scene_api = client.scene if client is not None else console.viser.scene
        atomic = client.atomic if client is not None else console.viser.atomic
        flush = client.flush if client is not None else console.viser.flush
        self.view = MissionView()
        # The scene made when the tab's socket opened (same connection, same client
        # scope), with the building already sent; else a new one.
        self.scene = (
            early.scene
            if early is not None and early.scene is not None
            else SceneView(scene_api, atomic, flush=flush)
        )
        self.gui = ConsoleGui(gui_api, console.server_url, api.token)
        self.site_id: str | None = None
        self.site_rooms: list[tuple[str, str]] = []
        self.stream: EventStream | None = None
        self.stream_state: str = "idle"
        self.stream_detail = ""
        self.replay_events: list[dict[str, Any]] = []
        self.replay_index = 0
        self.replay_playing = False
        self._replay_thread: threading.Thread | None = None
        self._pending: set[str] = set()
        self._pose_entry: list[Any] | None = None
        self._last_status = 0.0
        self._last_draw = 0.0
        self.preview: dict[str, float] = {}
        self._remembered: list[str] = []
        self._camera_size: tuple[int, int] | None = None
        self._prebuilt: tuple[str, list[Any] | None] | None = None
        self._fitted_at: tuple[float, float, float] | None = None
        self._closed = False
        g = self.gui
        g.on_site = self._safe(self.select_site)
        g.on_start = self._safe(self.start_mission)
        g.on_cancel = self._safe(self.cancel_mission)
        g.on_watch = self._safe(self.watch)
        g.on_replay_load = self._safe(self.load_replay)
        g.on_play = self._safe(self.toggle_play)
        g.on_scrub = self._safe(self.scrub)
        g.on_token = self._safe(console.set_token)
        g.on_target = self._safe(self.preview_belief)
        g.on_show_where = self._safe(self.show_where)
        g.on_show_moves = self._safe(self.show_moves)
        self.building_at_socket_open = early is not None and early.sent_at is not None
        """The tab's building was sent when its socket opened (`EarlyScene`)."""
        if self.building_at_socket_open:
            assert early is not None
            self._prebuilt = early.prebuilt
        # The building before the panel: the page's first useful frame. The whole wait
        # also when the building went out at socket open: the page then gets it during
        # its own start-up (busy, 0.1-0.4 s tasks) and would take a panel that followed
        # in the same task (traced at load 8.7: the labels and the panel together, then
        # a 1 s task before the building's frame).
        key = None if client is None else int(client.client_id)
        if self.building_at_socket_open:
            if client is not None:
                time.sleep(PANEL_AFTER_BUILDING_S)
        elif self._prebuild():
            console.tab_time(key, "building_sent")
            if client is not None:
                time.sleep(PANEL_AFTER_BUILDING_S)
        g.build()
        console.tab_time(key, "panel_sent")
        if client is not None:
            client.camera.on_update(lambda cam: self._camera_moved())

    def _prebuild(self) -> bool:
        """Send the first site's building (if the console has it already) before the GUI
        panel, so the page can draw it before the panel's hundred messages follow;
        `select_site` then keeps it. True when it sent one."""
        site_id = self.console.preferred_site() if self.console.connected else None
        layout = self.console.cached_layout(site_id) if site_id is not None else None
        if layout is None:
            return False
        with self.lock:
            self.scene.build(layout, self.console.cached_objects(site_id) or [])
            self._prebuilt = (site_id, self.console.cached_objects(site_id))
        return True

    def close(self) -> None:
        self._closed = True
        self.replay_playing = False
        if self.stream is not None:
            self.stream.stop(join=False)

    def _safe(self, fn: Any) -> Any:
        """GUI callbacks report errors in the panel instead of dying in viser's pool."""

        def run(*args: Any) -> None:
            try:
                fn(*args)
            except ServerError as exc:
                self.message(f"**error:** {exc}")
            except Exception as exc:  # noqa: BLE001 - shown to the operator, logged
                log.exception("console action failed")
                self.message(f"**error:** {type(exc).__name__}: {exc}")

        return run

    def message(self, text: str) -> None:
        self.gui.message.content = text

    def refresh_all(self) -> None:
        """Fill a new tab from what the console already knows."""
        self.refresh_connection()
        if self.console.connected:
            self.on_sites()
        elif self.console.error:
            self.message(self.console.error)
        self.gui.set_missions(self.console.missions)
        self.refresh_suggestions()

    def refresh_connection(self) -> None:
        c = self.console
        self.gui.connection.content = stream_html(
            self.stream_state, self.stream_detail, c.connected, c.server_detail
        )

    def refresh_suggestions(self) -> None:
        labels = self.console.known_labels(self._remembered)
        if labels != self.gui.known_objects:
            self.gui.set_known_objects(labels)

    def on_sites(self) -> None:
        sites = self.console.sites
        ids = [str(s["id"]) for s in sites]
        preferred = self.site_id
        if preferred not in ids:
            preferred = self.console.preferred_site()
        self.gui.set_sites(sites, preferred)
        if preferred is not None and preferred != self.site_id:
            self.select_site(preferred)

    # --- camera -----------------------------------------------------------------------
    def _screen_camera(self) -> ScreenCamera | None:
        if self.client is None:
            return None
        cam = self.client.camera
        w, h = int(cam.image_width), int(cam.image_height)
        if w <= 0 or h <= 0:
            return None
        pos = tuple(float(v) for v in cam.position)
        wxyz = tuple(float(v) for v in cam.wxyz)
        return ScreenCamera(pos, wxyz, float(cam.fov), w, h)  # type: ignore[arg-type]

    def _camera_moved(self) -> None:
        """The tab's camera or canvas changed: fit on the first report and on a resize;
        place the labels for the new view."""
        cam = self.client.camera
        size = (int(cam.image_width), int(cam.image_height))
        if size[0] > 0 and size[1] > 0 and size != self._camera_size:
            self._camera_size = size
            # Refit on a resize only while the view is still the fitted one: a camera the
            # operator (or Show where) moved stays where it was put.
            here = tuple(float(v) for v in cam.position)
            if self._fitted_at is None or math.dist(here, self._fitted_at) < 0.05:
                self.fit_camera()
                return
        with self.lock:
            self.scene.relayout(self._screen_camera())

    def fit_camera(self) -> None:
        """Show the whole building at this tab's canvas size."""
        layout = self.scene.layout
        if layout is None or self.client is None:
            return
        cam = self.client.camera
        w, h = int(cam.image_width), int(cam.image_height)
        if w <= 0 or h <= 0:
            return
        position, target = fit_camera(layout.bounds, layout.center[2], float(cam.fov), w, h)
        with self.client.atomic():
            cam.up_direction = (0.0, 0.0, 1.0)
            cam.position = position
            cam.look_at = target
        self._fitted_at = position
        fitted = ScreenCamera.looking_at(position, target, float(cam.fov), w, h)
        with self.lock:
            self.scene.relayout(fitted)

    def show_where(self) -> None:
        """Bring the camera close to the object the mission found."""
        pos = self.view.found_position()
        if pos is None or self.client is None:
            self.message("nothing found to show")
            return
        target = (pos[0], pos[1], pos[2])
        # Look from the side away from the robot (it stands next to what it inspected, and
        # would hide it), from above.
        away = (0.0, -1.0)
        if self.view.pose is not None:
            dx, dy = pos[0] - self.view.pose.x, pos[1] - self.view.pose.y
            norm = math.hypot(dx, dy)
            if norm > 0.05:
                away = (dx / norm, dy / norm)
        position = (pos[0] + 3.5 * away[0], pos[1] + 3.5 * away[1], pos[2] + 5.0)
        cam = self.client.camera
        with self.client.atomic():
            cam.position = position
            cam.look_at = target
        self.message(
            f"camera on the {self.view.target or 'object'} at ({pos[0]:.1f}, {pos[1]:.1f})"
        )

    def show_moves(self, show: bool) -> None:
        with self.lock:
            self.scene.set_show_all_moves(show, self.view)

    # --- sites ------------------------------------------------------------------------
    def refresh_objects(self) -> None:
        """Re-read the site's remembered objects (a mission may have added some)."""
        if self.site_id is None:
            return
        _, objects = self.console.site_data(self.site_id, refresh=True)
        self._remembered = [label for _, label, _ in objects]
        with self.lock:
            self.scene.draw_objects(objects)
        self.refresh_suggestions()

    def select_site(self, site_id: str) -> None:
        """Draw a site's building and remembered objects; fill the start rooms."""
        if not site_id or site_id.startswith("("):
            return
        if site_id == self.site_id and self.scene.layout is not None:
            return
        layout = self.console.site_layout(site_id)
        # The building first; the remembered objects need the site's scene graph, which
        # the server may still be building (seconds): they follow when it answers.
        objects = self.console.cached_objects(site_id)
        if objects is None:
            threading.Thread(
                target=self._safe(self._objects_arrived), args=(site_id,), daemon=True
            ).start()
        with self.lock:
            self.site_id = site_id
            self.site_rooms = [(r.id, r.label) for r in layout.rooms.values()]
            self.view.room_labels = {r.id: r.label for r in layout.rooms.values()}
            pre, self._prebuilt = self._prebuilt, None
            if pre is not None and pre[0] == site_id and self.scene.layout is layout:
                if objects is not None and pre[1] is None:
                    self.scene.draw_objects(objects)  # they arrived since the prebuild
            else:
                self.scene.build(layout, objects or [])
            if self.view.mission_id is not None:
                self.scene.draw(self.view, set(), full=True)
        self.gui.set_rooms(self.site_rooms)
        self.gui.set_sites(self.console.sites, site_id)
        self.gui.title.content = (
            f"### SEEK console\nserver `{self.api.base_url}` · site **{layout.name}** "
            f"(#{site_id}, {len(layout.rooms)} rooms)"
        )
        self._remembered = [label for _, label, _ in objects or []]
        self.refresh_suggestions()
        self.fit_camera()

    def _objects_arrived(self, site_id: str) -> None:
        _, objects = self.console.site_data(site_id)
        if site_id != self.site_id or self._closed:
            return
        self._remembered = [label for _, label, _ in objects]
        with self.lock:
            self.scene.draw_objects(objects)
        self.refresh_suggestions()

    # --- missions ---------------------------------------------------------------------
    def start_mission(self) -> None:
        target = self.gui.target.value.strip()
        if not target:
            self.message("**error:** type a target object first")
            return
        if self.site_id is None:
            self.message("**error:** no site selected")
            return
        mission = self.api.start_mission(
            self.site_id, target, self.gui.selected_start_room(), idempotency_key=str(uuid.uuid4())
        )
        self.message(f"started mission `{mission['id']}` for *{target}*")
        self.gui.set_resolution(mission.get("target_resolved"))
        self.watch(str(mission["id"]), mission)

    def preview_belief(self, target: str) -> None:
        """Before any mission is watched, colour the rooms by the belief the next mission
        for this target would start from (`GET /api/sites/{id}/belief`)."""
        target = target.strip()
        if not target or self.site_id is None or self.view.mission_id is not None:
            return
        try:
            data = self.api.belief(self.site_id, target)
        except ServerError as exc:
            if exc.status in (422, 503):  # an unusable target, or the RSN still loading
                return
            raise
        rooms = data.get("rooms") if isinstance(data, dict) else None
        with self.lock:
            if self.view.mission_id is not None or self.gui.target.value.strip() != target:
                return  # a mission started, or the operator typed on, meanwhile
            if isinstance(rooms, dict):
                self.preview = {str(k): float(v) for k, v in rooms.items()}
                self.scene.draw_belief(self.preview)
                self.gui.status.content = (
                    f"**Mission:** none · rooms coloured by P(*{target}*) the next mission "
                    f"would start from ({data.get('source', 'prior')})"
                )

    def cancel_mission(self) -> None:
        mid = self.view.mission_id
        if mid is None or self.stream_state == "replay":
            self.message("**error:** no live mission to cancel")
            return
        self.api.cancel_mission(mid)
        self.message(f"cancel requested for `{mid}`")

    def _begin(self, mission_id: str, mission: dict[str, Any]) -> None:
        """Forget the last mission's view and panels; follow this one in the picker."""
        self.view.reset(mission_id)
        self.view.target = mission.get("target")
        self._pending = set()
        self.scene.clear_mission()
        self.gui.result.content = ""
        self.gui.show_where.visible = False
        self.gui.progress.content = self.view.progress_html()
        self.gui.camera.content = camera_html(None)
        self.gui.follow_mission(mission)
        self._refresh_status()

    def watch(self, mission_id: str, mission: dict[str, Any] | None = None) -> None:
        """Follow a mission live (events from the start, then live)."""
        self.replay_playing = False
        mission = mission or self.api.mission(mission_id)
        if mission.get("site_id") and str(mission["site_id"]) != self.site_id:
            self.select_site(str(mission["site_id"]))
        if self.stream is not None:
            self.stream.stop(join=False)
        self.gui.set_resolution(mission.get("target_resolved"))
        with self.lock:
            self.gui.replay_folder.visible = False
            self._begin(mission_id, mission)
        stream = EventStream(
            self.api,
            mission_id,
            on_event=lambda ev, s=mission_id: self._on_event(s, ev),
            on_state=lambda st, d, s=mission_id: self._on_stream_state(s, st, d),
            transport=self.console.transport,  # type: ignore[arg-type]
            is_finished=lambda: self.view.result is not None,
            last_seq=lambda: self.view.last_seq,
        )
        self.stream = stream
        stream.start()

    def _on_event(self, mission_id: str, event: dict[str, Any]) -> None:
        with self.lock:
            if self.view.mission_id != mission_id or self.stream_state == "replay":
                return
            try:
                changed = self.view.apply(event)
            except EventError as exc:
                log.warning("bad event from server: %s", exc)
                return
            if changed:
                self._pending |= changed
                if event.get("type") == "pose":
                    entry = [mission_id, event.get("seq"), event.get("t"), time.time(), None]
                    self.console.pose_trace.append(entry)
                    self._pose_entry = entry
        if changed:
            self.console.wake()

    def draw_pending(self) -> None:
        """Draw what changed since the last call (the console's draw thread calls it)."""
        with self.lock:
            changed, self._pending = self._pending, set()
            if not changed or self.stream_state == "replay":
                return
            self._draw(changed)
        if "result" in changed:
            # The mission may have taught the site new objects: show them.
            try:
                self.refresh_objects()
            except Exception:  # noqa: BLE001 - the view must keep drawing
                log.exception("could not refresh the remembered objects")

    def _draw(self, changed: set[str], full: bool = False) -> None:
        self.scene.draw(self.view, changed, full=full)
        if ("pose" in changed or full) and self.view.pose is not None and not full:
            # Server publish time -> handed to viser (seconds), for diagnostics.
            now_t = time.time()
            self.console.pose_draw_lag_s.append(now_t - self.view.pose.t)
            if self._pose_entry is not None and self._pose_entry[4] is None:
                self._pose_entry[4] = now_t
        if full or "camera" in changed:
            self.gui.camera.content = camera_html(self.view.camera)
        now = time.monotonic()
        # Pose-only changes refresh the text panels at most every STATUS_EVERY_S.
        if full or changed - {"pose", "camera"} or now - self._last_status >= STATUS_EVERY_S:
            self._last_status = now
            self._refresh_status()
            progress = self.view.progress_html()
            if self.gui.progress.content != progress:
                self.gui.progress.content = progress
        if full or "result" in changed:
            banner = self.view.result_html()
            if self.gui.result.content != banner:
                self.gui.result.content = banner
            self.gui.show_where.visible = self.view.found_position() is not None and bool(
                (self.view.result or {}).get("success")
            )

    def _on_stream_state(self, mission_id: str, state: StreamState, detail: str) -> None:
        with self.lock:
            if self.view.mission_id != mission_id or self.stream_state == "replay":
                return
            self.stream_state = state
            self.stream_detail = detail if state == "lost" else ""
            self.view.stream = state
            self.refresh_connection()

    def _refresh_status(self) -> None:
        self.gui.status.content = self.view.status_markdown()

    # --- replay -----------------------------------------------------------------------
    def load_replay(self, mission_id: str) -> None:
        """Read a finished mission's stored events; show its end state, ready to play."""
        mission = self.api.mission(mission_id)
        if mission.get("status") not in TERMINAL_STATUSES:
            self.message(f"mission `{mission_id}` is still {mission.get('status')}; watch it live")
            return
        if self.stream is not None:
            self.stream.stop(join=False)
            self.stream = None
        if mission.get("site_id") and str(mission["site_id"]) != self.site_id:
            self.select_site(str(mission["site_id"]))
        events = self.api.mission_events(mission_id)
        with self.lock:
            self.stream_state = "replay"
            self.stream_detail = f"{mission_id}, {len(events)} events"
            self.replay_events = events
            self.replay_playing = False
            self._begin(mission_id, mission)
            self.replay_index = 0
            self.refresh_connection()
            self.gui.replay_folder.visible = True
        n = max(1, len(events))
        self.gui.scrub.max = n
        self.gui.scrub.value = n  # triggers scrub(): shows the end state
        self.scrub(n)
        self.message(f"replay of mission `{mission_id}` ({mission.get('target')}) loaded")

    def scrub(self, index: int) -> None:
        """Show the mission as it was after its first `index` events."""
        with self.lock:
            if self.stream_state != "replay":
                return
            index = max(0, min(index, len(self.replay_events)))
            if index == self.replay_index and self.view.events_applied == index and index:
                return
            mid = self.view.mission_id
            target = self.view.target
            if index < self.view.events_applied:
                self.view.reset(mid)
                self.view.target = target
                self.scene.clear_mission()
            for ev in self.replay_events[self.view.events_applied : index]:
                try:
                    self.view.apply(ev)
                except EventError as exc:
                    log.warning("bad stored event: %s", exc)
                    self.view.events_applied += 1
            self.replay_index = index
            self._draw(set(), full=True)
            t0 = self.replay_events[0].get("t", 0.0) if self.replay_events else 0.0
            t = self.view.last_t or t0
            self.gui.replay_info.content = (
                f"event {index} / {len(self.replay_events)}, t = {t - t0:.1f} s"
                + (" (playing)" if self.replay_playing else "")
            )

    def toggle_play(self) -> None:
        if self.stream_state != "replay" or not self.replay_events:
            self.message("**error:** load a replay first")
            return
        if self.replay_playing:
            self.replay_playing = False
            return
        if self.replay_index >= len(self.replay_events):
            self.replay_index = 0
            self.scrub(0)
        self.replay_playing = True
        self._replay_thread = threading.Thread(target=self._play_loop, daemon=True)
        self._replay_thread.start()

    def _play_loop(self) -> None:
        try:
            self._play()
        except Exception:  # noqa: BLE001 - a thread: say why the replay stopped
            log.exception("replay stopped")
            self.message("**error:** the replay stopped (see the console's log)")
        finally:
            self.replay_playing = False

    def _play(self) -> None:
        events = self.replay_events
        while self.replay_playing and not self._closed:
            i = self.replay_index
            if i >= len(events):
                break
            t_now = events[i - 1].get("t", 0.0) if i > 0 else events[0].get("t", 0.0)
            t_next = events[i].get("t", t_now)
            speed = max(0.1, float(self.gui.speed.value))
            delay = min(1.0, max(0.0, (t_next - t_now) / speed))
            if delay:
                time.sleep(delay)
            # Batch events that are closer than a frame apart.
            j = i + 1
            while j < len(events) and (events[j].get("t", t_next) - t_next) / speed < 1 / 30:
                j += 1
            self.scrub(j)
            self.gui.scrub.value = j


@dataclass
class ConsoleHandle:
    """A running console: its URL, the `Console` itself, and `stop()`."""

    console: Console
    host: str

    @property
    def port(self) -> int:
        return self.console.port

    @property
    def url(self) -> str:
        host = "127.0.0.1" if self.host in ("0.0.0.0", "") else self.host
        return f"http://{host}:{self.port}"

    def stop(self) -> None:
        self.console.stop()


def run_console(
    server_url: str,
    token: str | None,
    port: int = 8080,
    host: str = "127.0.0.1",
    poll_s: float = 2.0,
    transport: str = "ws",
) -> ConsoleHandle:
    """Start a console on `host:port` attached to the server at `server_url`; returns at once."""
    console = Console(server_url, token, port=port, host=host, poll_s=poll_s, transport=transport)
    console.start()
    return ConsoleHandle(console, host)
