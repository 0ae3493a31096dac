"""GUI: the console's controls in viser's side panel.

Site selector, target text box with suggestions (the RSN's known objects, else the
site's remembered objects), start room, Start / Cancel, the mission list, the replay
controls (load, play / pause, scrub, speed), the token field, the connection and stream
status, the mission status text and the colour legend. This module only builds widgets
and formats their text; `console.app.Console` wires the callbacks to the server client.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from console.scene import legend_html

if TYPE_CHECKING:
    import viser

AUTO_ROOM = "(robot's current room)"
NO_SITE = "(no site)"
NO_MISSION = "(no mission)"
NO_SUGGESTION = "(suggestions)"
MAX_MISSIONS_LISTED = 30


def mask_token(token: str | None) -> str:
    """How the token in use is shown: never whole, only its last four characters."""
    if not token:
        return "no token set"
    return f"token in use: …{token[-4:]}"


def suggest(known: list[str], typed: str, limit: int = 8) -> list[str]:
    """Known object labels matching what the operator typed (prefix matches first)."""
    typed = typed.strip().lower()
    uniq = sorted(set(k for k in known if k.strip()), key=str.lower)
    if not typed:
        return uniq[:limit]
    prefix = [k for k in uniq if k.lower().startswith(typed)]
    inner = [k for k in uniq if typed in k.lower() and k not in prefix]
    return (prefix + inner)[:limit]


def room_options(rooms: list[tuple[str, str]]) -> dict[str, str]:
    """Start-room choices by label (what the view shows), each mapped to its room id; a
    label two rooms share gets the id added so every choice is one room."""
    seen: dict[str, int] = {}
    for _rid, label in rooms:
        seen[label] = seen.get(label, 0) + 1
    out: dict[str, str] = {}
    for rid, label in rooms:
        text = label if seen[label] == 1 and label != AUTO_ROOM else f"{label} · {rid}"
        out[text] = rid
    return out


def resolution_html(resolved: dict[str, Any] | None) -> str:
    """The target's resolution line: "searching for: defibrillator (from 'AED', 0.93)",
    flagged when no label of the site's detector is of that class."""
    if not resolved:
        return ""
    cls = _esc(str(resolved.get("class", "?")))
    query = _esc(str(resolved.get("query", "")))
    conf = float(resolved.get("confidence") or 0.0)
    known = bool(resolved.get("known", True))
    flag = (
        ""
        if known
        else " <b style='color:#c62828' data-known='false'>unknown to this site's detector</b>"
    )
    return (
        f"<div id='seek-resolution' data-class='{cls}'>searching for: <b>{cls}</b> "
        f"(from '{query}', {conf:.2f}){flag}</div>"
    )


def site_option(s: dict[str, Any]) -> str:
    return f"{s.get('name', '?')} (#{s.get('id')})"


def mission_option(m: dict[str, Any]) -> str:
    return f"{m.get('id')} · {m.get('target', '?')} · {m.get('status', '?')}"


def missions_markdown(missions: list[dict[str, Any]]) -> str:
    """The mission list: newest first, id, target, site, status."""
    if not missions:
        return "*no missions yet*"
    rows = ["| mission | target | site | status |", "|---|---|---|---|"]
    for m in missions[:MAX_MISSIONS_LISTED]:
        rows.append(
            f"| `{str(m.get('id', '?'))[:12]}` | {m.get('target', '?')} | "
            f"{m.get('site_id', '?')} | **{m.get('status', '?')}** |"
        )
    return "\n".join(rows)


def camera_html(frame: dict[str, Any] | None) -> str:
    """The robot's camera: the RGB and the semantic image side by side, detections boxed.

    The event's JPEG goes to the page as it came (a data URL, not decoded and re-encoded);
    boxes are absolutely placed in percent of the image, so they scale with it.
    """
    if not frame:
        return "<div id='seek-camera' style='font-size:0.8em;color:#666'>no camera image yet</div>"
    w = float(frame.get("width") or 1)
    h = float(frame.get("height") or 1)
    boxes = ""
    for b in frame.get("boxes") or []:
        try:
            x0, y0, x1, y1 = (float(v) for v in b["box"])
        except (KeyError, TypeError, ValueError):
            continue
        label = _esc(f"{b.get('label', '?')} {float(b.get('confidence', 0)):.2f}")
        boxes += (
            f"<div class='seek-box' style='position:absolute;left:{100 * x0 / w:.1f}%;"
            f"top:{100 * y0 / h:.1f}%;width:{100 * (x1 - x0) / w:.1f}%;"
            f"height:{100 * (y1 - y0) / h:.1f}%;border:2px solid #ffd600;box-sizing:border-box'>"
            f"<span style='position:absolute;{'right' if x0 / w > 0.5 else 'left'}:0;"
            "bottom:100%;background:#ffd600;color:#000;"
            f"font-size:10px;line-height:12px;padding:0 2px;white-space:nowrap'>{label}</span>"
            "</div>"
        )

    def img(key: str, title: str) -> str:
        data = frame.get(key)
        if not isinstance(data, str):
            return ""
        return (
            "<div style='position:relative;flex:1'>"
            f"<img class='seek-camera-{key}' alt='{title}' title='{title}' "
            f"src='data:image/jpeg;base64,{data}' style='width:100%;display:block'/>"
            f"{boxes}</div>"
        )

    t = frame.get("t")
    when = f"mission time {float(t):.1f} s" if isinstance(t, int | float) else ""
    return (
        f"<div id='seek-camera' data-t='{t}'><div style='display:flex;gap:4px'>"
        f"{img('rgb', 'camera')}{img('semantic', 'semantic')}</div>"
        f"<div style='font-size:0.75em;color:#666'>front camera and its semantic image · "
        f"{when}</div></div>"
    )


def stream_html(state: str, detail: str, connected: bool, server_detail: str) -> str:
    """Connection banner: the event stream's state, and the server when unreachable."""
    colors = {
        "live": "#2e7d32",
        "lost": "#c62828",
        "connecting": "#f9a825",
        "closed": "#546e7a",
        "idle": "#546e7a",
        "replay": "#6a1b9a",
    }
    labels = {
        "live": "stream live",
        "lost": "STREAM LOST — reconnecting",
        "connecting": "connecting to stream",
        "closed": "stream ended",
        "idle": "no stream",
        "replay": "replay",
    }
    color = colors.get(state, "#546e7a")
    text = labels.get(state, state)
    extra = f" — {_esc(detail)}" if detail else ""
    html = (
        f"<div id='seek-stream' data-state='{state}' style='background:{color};color:white;"
        f"padding:4px 8px;border-radius:4px'><b>{text}</b>{extra}</div>"
    )
    if not connected:
        html = (
            "<div style='background:#c62828;color:white;padding:4px 8px;border-radius:4px;"
            f"margin-bottom:2px'><b>server unreachable</b> — {_esc(server_detail)}; retrying"
            "</div>" + html
        )
    return html


def _esc(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")[:200]


class ConsoleGui:
    """The widgets; `on_*` attributes are set by the app before `build()`."""

    def __init__(self, gui: viser.GuiApi, server_url: str, token: str | None):
        self.gui_api = gui
        self.server_url = server_url
        self.token = token
        self.on_site: Callable[[str], None] = lambda site_id: None
        self.on_start: Callable[[], None] = lambda: None
        self.on_cancel: Callable[[], None] = lambda: None
        self.on_watch: Callable[[str], None] = lambda mission_id: None
        self.on_replay_load: Callable[[str], None] = lambda mission_id: None
        self.on_play: Callable[[], None] = lambda: None
        self.on_scrub: Callable[[int], None] = lambda index: None
        self.on_token: Callable[[str], None] = lambda token: None
        self.on_target: Callable[[str], None] = lambda target: None
        self.on_show_where: Callable[[], None] = lambda: None
        self.on_show_moves: Callable[[bool], None] = lambda show: None
        self.known_objects: list[str] = []
        self._mission_ids: dict[str, str] = {}
        self.followed: str | None = None
        self._site_ids: dict[str, str] = {}
        self._room_ids: dict[str, str] = {}

    def build(self) -> None:
        gui = self.gui_api
        gui.configure_theme(control_width="large", show_logo=False, show_share_button=False)
        panel = gui.main_panel
        panel.dock_right()
        panel.set_width(400)
        self.title = gui.add_markdown(f"### SEEK console\nserver `{self.server_url}`")
        self.connection = gui.add_html(stream_html("idle", "", True, ""))
        self.result = gui.add_html("")
        self.show_where = gui.add_button("Show where", color="green", visible=False)
        self.progress = gui.add_html("")
        self.status = gui.add_markdown("**Mission:** none")

        with gui.add_folder("Camera"):
            self.camera = gui.add_html(camera_html(None))

        with gui.add_folder("Mission"):
            self.site = gui.add_dropdown("Site", [NO_SITE], initial_value=NO_SITE)
            self.target = gui.add_text("Target", "", hint="Object to find, e.g. fire extinguisher")
            self.suggestions = gui.add_dropdown(
                "Suggestions",
                [NO_SUGGESTION],
                initial_value=NO_SUGGESTION,
                hint="Objects the RSN knows; pick one to fill the target",
            )
            self.start_room = gui.add_dropdown("Start room", [AUTO_ROOM], initial_value=AUTO_ROOM)
            self.start_room_id = gui.add_html("")  # the chosen room's id, in small print
            self.start = gui.add_button("Start mission", color="green")
            self.cancel = gui.add_button("Cancel mission", color="red")
            self.message = gui.add_markdown("")
            self.resolution = gui.add_html("")  # what the target resolved to

        with gui.add_folder("Missions"):
            self.mission_list = gui.add_markdown("*no missions yet*")
            self.mission_pick = gui.add_dropdown("Mission", [NO_MISSION], initial_value=NO_MISSION)
            self.watch = gui.add_button("Watch live")
            self.replay_load = gui.add_button("Load replay")

        # Hidden until a replay is loaded, then shown open (a folder's open state is the
        # browser's: it opens on first show with expand_by_default).
        self.replay_folder = gui.add_folder("Replay", expand_by_default=True, visible=False)
        with self.replay_folder:
            self.play = gui.add_button("Play / Pause")
            self.scrub = gui.add_slider("Event", min=0, max=1, step=1, initial_value=0)
            self.speed = gui.add_slider("Speed", min=0.5, max=20.0, step=0.5, initial_value=4.0)
            self.replay_info = gui.add_markdown("*no replay loaded*")

        with gui.add_folder("Legend"):
            gui.add_html(legend_html())
            self.show_moves = gui.add_checkbox("Every room's next move", initial_value=True)

        with gui.add_folder("Connection", expand_by_default=False):
            self.token_info = gui.add_markdown(mask_token(self.token))
            self.token_field = gui.add_text("Token", "", hint="Bearer token (viewer or operator)")
            self.token_apply = gui.add_button("Use token")

        self.site.on_update(lambda _: self._pick_site())
        self.target.on_update(lambda _: self._target_changed())
        self.suggestions.on_update(lambda _: self._pick_suggestion())
        self.start_room.on_update(lambda _: self._show_room_id())
        self.start.on_click(lambda _: self.on_start())
        self.cancel.on_click(lambda _: self.on_cancel())
        self.watch.on_click(lambda _: self._with_mission(self.on_watch))
        self.replay_load.on_click(lambda _: self._with_mission(self.on_replay_load))
        self.play.on_click(lambda _: self.on_play())
        self.scrub.on_update(lambda _: self.on_scrub(int(self.scrub.value)))
        self.token_apply.on_click(lambda _: self._apply_token())
        self.show_where.on_click(lambda _: self.on_show_where())
        self.mission_pick.on_update(lambda _: self._picked())
        self.show_moves.on_update(lambda _: self.on_show_moves(bool(self.show_moves.value)))

    def follow_mission(self, mission: dict[str, Any]) -> None:
        """Select `mission` in the picker (added at the top when the list lacks it yet)."""
        mid = str(mission["id"])
        label = next((k for k, v in self._mission_ids.items() if v == mid), None)
        if label is None:
            label = mission_option(mission)
            self._mission_ids = {label: mid, **self._mission_ids}
            self.mission_pick.options = list(self._mission_ids)
        self.followed = mid
        if self.mission_pick.value != label:
            self.mission_pick.value = label

    def selected_mission(self) -> str | None:
        return self._mission_ids.get(self.mission_pick.value)

    # --- updates from the app ---------------------------------------------------------
    def set_sites(self, sites: list[dict[str, Any]], selected: str | None) -> None:
        self._site_ids = {site_option(s): str(s["id"]) for s in sites}
        labels = list(self._site_ids) or [NO_SITE]
        if list(self.site.options) != labels:
            self.site.options = labels
        for label, sid in self._site_ids.items():
            if sid == selected and self.site.value != label:
                self.site.value = label

    def selected_site(self) -> str | None:
        return self._site_ids.get(self.site.value)

    def set_rooms(self, rooms: list[tuple[str, str]]) -> None:
        """Start rooms by label, sorted; `selected_start_room` gives the id."""
        self._room_ids = room_options(sorted(rooms, key=lambda r: (r[1].lower(), r[0])))
        self.start_room.options = [AUTO_ROOM, *self._room_ids]
        self.start_room.value = AUTO_ROOM
        self._show_room_id()

    def _show_room_id(self) -> None:
        rid = self.selected_start_room()
        self.start_room_id.content = (
            f"<small style='color:#777' id='seek-start-room-id'>room id {_esc(rid)}</small>"
            if rid
            else ""
        )

    def set_resolution(self, resolved: dict[str, Any] | None) -> None:
        text = resolution_html(resolved)
        if self.resolution.content != text:
            self.resolution.content = text

    def set_known_objects(self, labels: list[str]) -> None:
        self.known_objects = labels
        self._refresh_suggestions()

    def set_missions(self, missions: list[dict[str, Any]]) -> None:
        text = missions_markdown(missions)
        if self.mission_list.content != text:  # unchanged text: send nothing to the page
            self.mission_list.content = text
        options = {mission_option(m): str(m["id"]) for m in missions[:MAX_MISSIONS_LISTED]}
        # The mission this tab follows (started, watched or replayed) stays selected, by id,
        # also when its status (part of the option text) changes.
        current_id = self.followed or self._mission_ids.get(self.mission_pick.value)
        if current_id and current_id not in options.values():
            keep = [(k, v) for k, v in self._mission_ids.items() if v == current_id]
            options = {**dict(keep), **options}
        self._mission_ids = options
        new_options = list(options) or [NO_MISSION]
        if list(self.mission_pick.options) != new_options:
            self.mission_pick.options = new_options
        for label, mid in options.items():
            if mid == current_id and self.mission_pick.value != label:
                self.mission_pick.value = label

    def selected_start_room(self) -> str | None:
        value = self.start_room.value
        if value == AUTO_ROOM:
            return None
        return self._room_ids.get(value, value)

    def _target_changed(self) -> None:
        self._refresh_suggestions()
        self.on_target(self.target.value)

    def _pick_site(self) -> None:
        sid = self.selected_site()
        if sid is not None:
            self.on_site(sid)

    def _refresh_suggestions(self) -> None:
        opts = suggest(self.known_objects, self.target.value)
        self.suggestions.options = [NO_SUGGESTION] + opts
        self.suggestions.value = NO_SUGGESTION

    def _pick_suggestion(self) -> None:
        value = self.suggestions.value
        if value != NO_SUGGESTION and value != self.target.value:
            self.target.value = value

    def _picked(self) -> None:
        mid = self._mission_ids.get(self.mission_pick.value)
        if mid:
            self.followed = mid

    def _with_mission(self, fn: Callable[[str], None]) -> None:
        mid = self._mission_ids.get(self.mission_pick.value)
        if mid:
            fn(mid)

    def _apply_token(self) -> None:
        token = self.token_field.value.strip()
        if token:
            self.token = token
            self.token_field.value = ""
            self.token_info.content = mask_token(token)
            self.on_token(token)
