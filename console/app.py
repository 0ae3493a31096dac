"""Console app: the viser server wired to the mission server's REST API and event stream.

`run_console(server_url, token, port)` starts a viser server (its own threads) and the
console's poller, and returns a `ConsoleHandle` with the URL and `stop()`. It works in
the same process as the mission server (`seek demo`, the tests) or on another machine
(`seek console`), because it talks to the server only through `console.client`.

Threads: viser runs GUI callbacks on its pool; one `EventStream` thread follows the
watched mission; one poller thread refreshes health, sites and the mission list every
`poll_s` seconds; one replay thread plays a stored mission. All of them change the view
under `Console.lock`.
"""

from __future__ import annotations

import logging
import threading
import time
import uuid
from collections import deque
from dataclasses import dataclass
from typing import Any

from console.client import EventStream, ServerClient, ServerError, StreamState
from console.gui import ConsoleGui, stream_html
from console.scene import SceneView, dsg_objects, layout_from_site, site_doc
from console.state import EventError, MissionView

log = logging.getLogger(__name__)

STATUS_EVERY_S = 0.5
DRAW_EVERY_S = 0.1
RSN_RETRY_S = 10.0


class Console:
    """One operator console: the view state, the scene, the GUI and the server client."""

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
        self.poll_s = poll_s
        self.transport = transport if transport in ("ws", "sse") else "ws"
        self.lock = threading.RLock()
        self.view = MissionView()
        self.viser = viser.ViserServer(host=host, port=port, label="SEEK console", verbose=False)
        self.scene = SceneView(self.viser)
        self.gui = ConsoleGui(self.viser, server_url, token)
        self.site_id: str | None = None
        self.site_rooms: list[tuple[str, str]] = []
        self.missions: list[dict[str, Any]] = []
        self.connected = False
        self.server_detail = ""
        self.stream: EventStream | None = None
        self.stream_state: str = "idle"
        self.stream_detail = ""
        self.replay_events: list[dict[str, Any]] = []
        self.replay_index = 0
        self.replay_playing = False
        self._replay_thread: threading.Thread | None = None
        self._pending: set[str] = set()
        self._rsn_objects: list[str] | None = None
        self.preview: dict[str, float] = {}
        self._rsn_asked_at = -RSN_RETRY_S
        self._remembered: list[str] = []
        self.pose_draw_lag_s: deque[float] = deque(maxlen=2000)
        self._draw_wake = threading.Event()
        self._stop = threading.Event()
        self._drawer = threading.Thread(
            target=self._draw_loop, name="seek-console-draw", daemon=True
        )
        self._poller = threading.Thread(
            target=self._poll_loop, name="seek-console-poll", daemon=True
        )
        self._wire()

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
        self.replay_playing = False
        if self.stream is not None:
            self.stream.stop()
        self._draw_wake.set()
        for thread in (self._poller, self._drawer):
            if thread.is_alive():
                thread.join(timeout=5.0)
        self.viser.stop()
        self.client.close()

    def _wire(self) -> None:
        g = self.gui
        g.on_site = self._safe(self.select_site)
        g.on_start = self._safe(self.start_mission)
        g.on_cancel = self._safe(self.cancel_mission)
        g.on_watch = self._safe(self.watch)
        g.on_replay_load = self._safe(self.load_replay)
        g.on_play = self._safe(self.toggle_play)
        g.on_scrub = self._safe(self.scrub)
        g.on_token = self._safe(self.set_token)
        g.on_target = self._safe(self.preview_belief)
        g.build()

    def _safe(self, fn: Any) -> Any:
        """GUI callbacks report errors in the panel instead of dying in viser's pool."""

        def run(*args: Any) -> None:
            try:
                fn(*args)
            except ServerError as exc:
                self._message(f"**error:** {exc}")
            except Exception as exc:  # noqa: BLE001 - shown to the operator, logged
                log.exception("console action failed")
                self._message(f"**error:** {type(exc).__name__}: {exc}")

        return run

    def _message(self, text: str) -> None:
        self.gui.message.content = text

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
                self._refresh_connection()
                self._load_sites()
            self.missions = self.client.missions()
            self.gui.set_missions(self.missions)
            self._refresh_suggestions()
        except ServerError as exc:
            if exc.status == 0:
                if self.connected or not self.server_detail:
                    self.connected = False
                    self.server_detail = str(exc)
                    self._refresh_connection()
            else:
                self._message(f"**error:** {exc}")
        except Exception:  # noqa: BLE001 - keep polling whatever happens
            log.exception("console poll failed")

    def _load_sites(self) -> None:
        sites = self.client.sites()
        ids = [str(s["id"]) for s in sites]
        preferred = self.site_id
        if preferred not in ids:
            demo = [str(s["id"]) for s in sites if "demo" in str(s.get("name", "")).lower()]
            preferred = (demo or ids or [None])[0]
        self.gui.set_sites(sites, preferred)
        self._refresh_suggestions()
        if preferred is not None and preferred != self.site_id:
            self.select_site(preferred)

    def _refresh_suggestions(self) -> None:
        """Target suggestions: the RSN's known objects when the server lists them, else
        the site's remembered objects and earlier missions' targets."""
        now = time.monotonic()
        if not self._rsn_objects and now - self._rsn_asked_at >= RSN_RETRY_S:
            # 503 while the server is still loading the RSN: ask again later.
            self._rsn_asked_at = now
            try:
                self._rsn_objects = self.client.known_objects()
            except ServerError:
                self._rsn_objects = []
        known = list(self._rsn_objects or []) or (
            self._remembered + [str(m.get("target", "")) for m in self.missions]
        )
        labels = sorted({k for k in known if k})
        if labels != self.gui.known_objects:
            self.gui.set_known_objects(labels)

    def refresh_objects(self) -> None:
        """Re-read the site's remembered objects (a mission may have added some)."""
        if self.site_id is None:
            return
        try:
            objects = dsg_objects(self.client.dsg(self.site_id))
        except ServerError as exc:
            log.warning("no DSG for site %s: %s", self.site_id, exc)
            return
        self._remembered = [label for _, label, _ in objects]
        self.scene.draw_objects(objects)
        self._refresh_suggestions()

    def select_site(self, site_id: str) -> None:
        """Draw a site's building and remembered objects; fill the start rooms."""
        if not site_id or site_id.startswith("("):
            return
        if site_id == self.site_id and self.scene.layout is not None:
            return
        site = self.client.site(site_id)
        doc = site_doc(site)
        layout = layout_from_site(doc)
        objects: list[tuple[str, str, tuple[float, float, float]]] = []
        try:
            objects = dsg_objects(self.client.dsg(site_id))
        except ServerError as exc:
            log.warning("no DSG for site %s: %s", site_id, exc)
        with self.lock:
            self.site_id = site_id
            self.site_rooms = [(r.id, r.label) for r in layout.rooms.values()]
            self.scene.build(layout, objects)
            if self.view.mission_id is not None:
                self.scene.draw(self.view, set(), full=True)
        self.gui.set_rooms(self.site_rooms)
        self.gui.set_sites(self.client.sites(), site_id)
        self.gui.title.content = (
            f"### SEEK console\nserver `{self.client.base_url}` · site **{layout.name}** "
            f"(#{site_id}, {len(layout.rooms)} rooms)"
        )
        self._remembered = [label for _, label, _ in objects]
        self._refresh_suggestions()
        self._frame_camera()

    def _frame_camera(self) -> None:
        layout = self.scene.layout
        if layout is None:
            return
        x0, y0, x1, y1 = layout.bounds
        cx, cy, cz = layout.center
        span = max(x1 - x0, y1 - y0, 4.0)
        position = (cx, cy - 0.3 * span, cz + 0.75 * span)
        self.viser.initial_camera.position = position
        self.viser.initial_camera.look_at = (cx, cy, cz)
        for client in self.viser.get_clients().values():
            client.camera.position = position
            client.camera.look_at = (cx, cy, cz)

    # --- missions ---------------------------------------------------------------------
    def start_mission(self) -> None:
        target = self.gui.target.value.strip()
        if not target:
            self._message("**error:** type a target object first")
            return
        if self.site_id is None:
            self._message("**error:** no site selected")
            return
        mission = self.client.start_mission(
            self.site_id, target, self.gui.selected_start_room(), idempotency_key=str(uuid.uuid4())
        )
        self._message(f"started mission `{mission['id']}` for *{target}*")
        self.watch(str(mission["id"]))

    def preview_belief(self, target: str) -> None:
        """Before any mission is watched, colour the rooms by the belief the next mission
        for this target would start from (`GET /api/sites/{id}/belief`)."""
        target = target.strip()
        if not target or self.site_id is None or self.view.mission_id is not None:
            return
        try:
            data = self.client.belief(self.site_id, target)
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
            self._message("**error:** no live mission to cancel")
            return
        self.client.cancel_mission(mid)
        self._message(f"cancel requested for `{mid}`")

    def watch(self, mission_id: str) -> None:
        """Follow a mission live (events from the start, then live)."""
        self.replay_playing = False
        mission = self.client.mission(mission_id)
        if mission.get("site_id") and mission["site_id"] != self.site_id:
            self.select_site(str(mission["site_id"]))
        if self.stream is not None:
            self.stream.stop(join=False)
        with self.lock:
            self.view.reset(mission_id)
            self.view.target = mission.get("target")
            self._pending = set()
            self.scene.clear_mission()
            self._refresh_status()
        stream = EventStream(
            self.client,
            mission_id,
            on_event=lambda ev, s=mission_id: self._on_event(s, ev),
            on_state=lambda st, d, s=mission_id: self._on_stream_state(s, st, d),
            transport=self.transport,  # type: ignore[arg-type]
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
                self._draw_wake.set()

    def _draw_loop(self) -> None:
        """Draw what changed, at most every DRAW_EVERY_S: the server may send poses faster
        than a browser can render them (30 Hz at pace 3), and viser would queue every one.
        Only the latest state is drawn, so the view never lags behind by more than a tick."""
        last_status = 0.0
        while not self._stop.is_set():
            if not self._draw_wake.wait(0.5):
                continue
            self._draw_wake.clear()
            with self.lock:
                changed, self._pending = self._pending, set()
                if changed and self.stream_state != "replay":
                    self.scene.draw(self.view, changed)
                    if "pose" in changed and self.view.pose is not None:
                        # Server publish time -> handed to viser (seconds), for diagnostics.
                        self.pose_draw_lag_s.append(time.time() - self.view.pose.t)
                    now = time.monotonic()
                    # Pose-only changes refresh the status text at most every STATUS_EVERY_S.
                    if changed != {"pose"} or now - last_status >= STATUS_EVERY_S:
                        last_status = now
                        self._refresh_status()
            if "result" in changed:
                # The mission may have taught the site new objects: show them.
                try:
                    self.refresh_objects()
                except Exception:  # noqa: BLE001 - the view must keep drawing
                    log.exception("could not refresh the remembered objects")
            self._stop.wait(DRAW_EVERY_S)

    def _on_stream_state(self, mission_id: str, state: StreamState, detail: str) -> None:
        with self.lock:
            if self.view.mission_id != mission_id or self.stream_state == "replay":
                return
            self.stream_state = state
            self.stream_detail = detail if state == "lost" else ""
            self.view.stream = state
            self._refresh_connection()

    def _refresh_connection(self) -> None:
        self.gui.connection.content = stream_html(
            self.stream_state, self.stream_detail, self.connected, self.server_detail
        )

    def _refresh_status(self) -> None:
        self.gui.status.content = self.view.status_markdown()

    def set_token(self, token: str) -> None:
        self.client.set_token(token)
        self.connected = False
        self.poll_once()

    # --- replay -----------------------------------------------------------------------
    def load_replay(self, mission_id: str) -> None:
        """Read a finished mission's stored events; show its end state, ready to play."""
        mission = self.client.mission(mission_id)
        if mission.get("status") not in ("succeeded", "failed", "cancelled", "interrupted"):
            self._message(f"mission `{mission_id}` is still {mission.get('status')}; watch it live")
            return
        if self.stream is not None:
            self.stream.stop(join=False)
            self.stream = None
        if mission.get("site_id") and mission["site_id"] != self.site_id:
            self.select_site(str(mission["site_id"]))
        events = self.client.mission_events(mission_id)
        with self.lock:
            self.stream_state = "replay"
            self.stream_detail = f"{mission_id}, {len(events)} events"
            self.replay_events = events
            self.replay_playing = False
            self.view.reset(mission_id)
            self.view.target = mission.get("target")
            self._refresh_connection()
        n = max(1, len(events))
        self.gui.scrub.max = n
        self.gui.scrub.value = n  # triggers scrub(): shows the end state
        self.scrub(n)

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
            self.scene.draw(self.view, set(), full=True)
            self._refresh_status()
            t0 = self.replay_events[0].get("t", 0.0) if self.replay_events else 0.0
            t = self.view.last_t or t0
            self.gui.replay_info.content = (
                f"event {index} / {len(self.replay_events)}, t = {t - t0:.1f} s"
                + (" (playing)" if self.replay_playing else "")
            )

    def toggle_play(self) -> None:
        if self.stream_state != "replay" or not self.replay_events:
            self._message("**error:** load a replay first")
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
        events = self.replay_events
        while self.replay_playing and not self._stop.is_set():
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
        self.replay_playing = False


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
