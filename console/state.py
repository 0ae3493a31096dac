"""Mission view state: the Contract-4 event stream folded into what the console draws.

The console draws only from events (ARCHITECTURE.md, Contract 4). `MissionView.apply`
takes one event dict (`{"type", "mission_id", "seq", "t", "payload"}`) and updates the
fields the scene reads; it returns the set of aspects that changed so the scene redraws
only those. Events are idempotent by `seq`: a reconnecting stream that replays events
from the start (or overlaps) changes nothing twice. This module does no I/O and imports
no viser, so it is tested with recorded events and no browser.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

Aspect = Literal[
    "status", "pose", "policy", "belief", "detections", "controller", "camera", "progress", "result"
]
StreamStatus = Literal["idle", "connecting", "live", "lost", "closed"]

TERMINAL_STATUSES = frozenset({"succeeded", "not_found", "failed", "cancelled", "interrupted"})
MAX_TRAIL_POINTS = 4000
TRAIL_MIN_STEP_M = 0.05


@dataclass(frozen=True)
class Pose:
    """The robot pose as last reported (world frame, metres and radians)."""

    x: float
    y: float
    z: float
    yaw: float
    room: str | None
    t: float


@dataclass(frozen=True)
class PolicyAction:
    """One room's action in the global policy: move to `room`, or search here."""

    kind: Literal["move", "search"]
    room: str


@dataclass(frozen=True)
class DetectionView:
    """A detection as the console shows it; keyed by `key` (object id or label+position)."""

    key: str
    label: str
    confidence: float
    position: tuple[float, float, float]
    status: Literal["candidate", "confirmed", "rejected"]
    object_id: str | None


class EventError(ValueError):
    """An event that does not have the Contract-4 shape; names the field at fault."""


def _num(payload: dict[str, Any], key: str, etype: str, default: float | None = None) -> float:
    value = payload.get(key, default)
    if value is None:
        raise EventError(f"{etype} event: payload.{key} is missing")
    try:
        out = float(value)
    except (TypeError, ValueError) as exc:
        raise EventError(f"{etype} event: payload.{key} is not a number: {value!r}") from exc
    if not math.isfinite(out):
        raise EventError(f"{etype} event: payload.{key} is not finite: {value!r}")
    return out


def _vec3(value: Any, etype: str) -> tuple[float, float, float]:
    if not isinstance(value, list | tuple) or len(value) not in (2, 3):
        raise EventError(f"{etype} event: payload.position must be [x, y] or [x, y, z]")
    vals = [float(v) for v in value]
    if len(vals) == 2:
        vals.append(0.0)
    return (vals[0], vals[1], vals[2])


@dataclass
class MissionView:
    """Everything drawn about one mission, built only from its events."""

    mission_id: str | None = None
    status: str = "idle"
    reason: str | None = None
    last_seq: int = -1
    last_t: float | None = None
    pose: Pose | None = None
    trail: list[tuple[float, float, float]] = field(default_factory=list)
    actions: dict[str, PolicyAction] = field(default_factory=dict)
    values: dict[str, float] = field(default_factory=dict)
    route: list[str] = field(default_factory=list)
    target: str | None = None
    belief: dict[str, float] = field(default_factory=dict)
    detections: dict[str, DetectionView] = field(default_factory=dict)
    controller_state: str | None = None
    controller_action: dict[str, Any] = field(default_factory=dict)
    controller_reason: str | None = None
    camera: dict[str, Any] | None = None  # the last `camera` event's payload
    progress: dict[str, Any] = field(default_factory=dict)  # the last `progress` payload
    distance_m: float = 0.0  # walked so far, summed over the pose events
    mission_t0: float | None = None  # mission time of the first pose
    mission_t: float | None = None  # mission time of the last pose
    room_labels: dict[str, str] = field(default_factory=dict)  # set by the console
    result: dict[str, Any] | None = None
    events_applied: int = 0
    stream: StreamStatus = "idle"
    stream_detail: str = ""

    @property
    def finished(self) -> bool:
        return self.status in TERMINAL_STATUSES

    def reset(self, mission_id: str | None) -> None:
        """Forget everything (a new mission is being watched, or a replay restarts)."""
        fresh = MissionView(mission_id=mission_id, room_labels=self.room_labels)
        self.__dict__.update(fresh.__dict__)

    def apply(self, event: dict[str, Any]) -> set[Aspect]:
        """Fold one event in; returns the aspects that changed (empty for a repeat)."""
        if not isinstance(event, dict):
            raise EventError("event must be a JSON object")
        etype = event.get("type")
        if not isinstance(etype, str):
            raise EventError("event.type is missing")
        seq_raw = event.get("seq")
        if not isinstance(seq_raw, int) or isinstance(seq_raw, bool):
            raise EventError(f"{etype} event: seq must be an integer, got {seq_raw!r}")
        mid = event.get("mission_id")
        if self.mission_id is not None and mid is not None and str(mid) != self.mission_id:
            return set()  # another mission's event; not ours to draw
        if seq_raw <= self.last_seq:
            return set()
        payload = event.get("payload") or {}
        if not isinstance(payload, dict):
            raise EventError(f"{etype} event: payload must be an object")
        t_raw = event.get("t")
        t = float(t_raw) if isinstance(t_raw, int | float) else (self.last_t or 0.0)
        handler = getattr(self, f"_on_{etype}", None)
        changed: set[Aspect] = set() if handler is None else handler(payload, t)
        # Unknown event types are skipped (forward compatible) but still consume the seq.
        self.last_seq = seq_raw
        self.last_t = t
        if mid is not None and self.mission_id is None:
            self.mission_id = str(mid)
        self.events_applied += 1
        return changed

    def apply_all(self, events: list[dict[str, Any]]) -> set[Aspect]:
        changed: set[Aspect] = set()
        for ev in events:
            changed |= self.apply(ev)
        return changed

    # --- one handler per event type -------------------------------------------------
    def _on_state(self, payload: dict[str, Any], t: float) -> set[Aspect]:
        status = payload.get("status")
        if not isinstance(status, str) or not status:
            raise EventError("state event: payload.status is missing")
        self.status = status
        self.reason = payload.get("reason")
        return {"status"}

    def _on_pose(self, payload: dict[str, Any], t: float) -> set[Aspect]:
        x = _num(payload, "x", "pose")
        y = _num(payload, "y", "pose")
        z = _num(payload, "z", "pose", 0.0)
        yaw = _num(payload, "yaw", "pose", 0.0)
        room = payload.get("room")
        if self.pose is not None:
            self.distance_m += math.hypot(x - self.pose.x, y - self.pose.y)
        mt = payload.get("t")
        if isinstance(mt, int | float) and math.isfinite(mt):
            self.mission_t = float(mt)
            if self.mission_t0 is None:
                self.mission_t0 = float(mt)
        self.pose = Pose(x, y, z, yaw, str(room) if room is not None else None, t)
        if not self.trail or math.dist(self.trail[-1][:2], (x, y)) >= TRAIL_MIN_STEP_M:
            self.trail.append((x, y, z))
            if len(self.trail) > MAX_TRAIL_POINTS:
                # Keep the shape: drop every other point of the older half.
                half = len(self.trail) // 2
                self.trail = self.trail[:half:2] + self.trail[half:]
        return {"pose"}

    def _on_policy(self, payload: dict[str, Any], t: float) -> set[Aspect]:
        actions_raw = payload.get("actions") or {}
        if not isinstance(actions_raw, dict):
            raise EventError("policy event: payload.actions must be an object")
        actions: dict[str, PolicyAction] = {}
        for room, act in actions_raw.items():
            if not isinstance(act, dict) or act.get("kind") not in ("move", "search"):
                raise EventError(
                    f"policy event: payload.actions[{room!r}].kind must be move|search"
                )
            actions[str(room)] = PolicyAction(act["kind"], str(act.get("room", room)))
        self.actions = actions
        values_raw = payload.get("values") or {}
        self.values = {
            str(k): float(v)
            for k, v in values_raw.items()
            if isinstance(v, int | float) and math.isfinite(v)
        }
        route = payload.get("route") or []
        if not isinstance(route, list):
            raise EventError("policy event: payload.route must be a list of room ids")
        self.route = [str(r) for r in route]
        return {"policy"}

    def _on_belief(self, payload: dict[str, Any], t: float) -> set[Aspect]:
        rooms = payload.get("rooms")
        if not isinstance(rooms, dict):
            raise EventError("belief event: payload.rooms must be an object {room: p}")
        belief: dict[str, float] = {}
        for room, p in rooms.items():
            try:
                pf = float(p)
            except (TypeError, ValueError) as exc:
                raise EventError(f"belief event: payload.rooms[{room!r}] is not a number") from exc
            if not math.isfinite(pf) or pf < -1e-9 or pf > 1 + 1e-9:
                raise EventError(f"belief event: payload.rooms[{room!r}] = {p!r} is not in [0, 1]")
            belief[str(room)] = min(1.0, max(0.0, pf))
        self.belief = belief
        if payload.get("target"):
            self.target = str(payload["target"])
        return {"belief"}

    def _on_detection(self, payload: dict[str, Any], t: float) -> set[Aspect]:
        label = payload.get("label")
        if not isinstance(label, str) or not label:
            raise EventError("detection event: payload.label is missing")
        position = _vec3(payload.get("position"), "detection")
        confidence = _num(payload, "confidence", "detection", 0.0)
        status = payload.get("status", "candidate")
        if status not in ("candidate", "confirmed", "rejected"):
            raise EventError(
                f"detection event: payload.status must be candidate|confirmed|rejected, "
                f"got {status!r}"
            )
        object_id = payload.get("object_id")
        key = (
            str(object_id)
            if object_id
            else f"{label}@{position[0]:.1f},{position[1]:.1f},{position[2]:.1f}"
        )
        self.detections[key] = DetectionView(
            key, label, confidence, position, status, str(object_id) if object_id else None
        )
        return {"detections"}

    def _on_controller(self, payload: dict[str, Any], t: float) -> set[Aspect]:
        state = payload.get("state")
        if not isinstance(state, str):
            raise EventError("controller event: payload.state is missing")
        self.controller_state = state
        action = payload.get("action") or {}
        self.controller_action = action if isinstance(action, dict) else {"value": action}
        reason = payload.get("reason")
        self.controller_reason = str(reason) if reason else None
        return {"controller"}

    def _on_camera(self, payload: dict[str, Any], t: float) -> set[Aspect]:
        if not isinstance(payload.get("rgb"), str):
            raise EventError("camera event: payload.rgb (base64 JPEG) is missing")
        self.camera = dict(payload)
        return {"camera"}

    def _on_progress(self, payload: dict[str, Any], t: float) -> set[Aspect]:
        self.progress = dict(payload)
        return {"progress"}

    def _on_result(self, payload: dict[str, Any], t: float) -> set[Aspect]:
        self.result = dict(payload)
        return {"result"}

    # --- plain words ------------------------------------------------------------------
    def room_words(self, room: str | None) -> str:
        if not room:
            return "?"
        label = self.room_labels.get(room, room)
        return label if label == room else f"{label} ({room})"

    def doing_words(self) -> str | None:
        """What the robot is doing, as an operator says it."""
        state = self.controller_state
        act = self.controller_action if isinstance(self.controller_action, dict) else {}
        where = self.room_words(act.get("room")) if act.get("room") else None
        target = self.target or "the target"
        if state == "navigate":
            if act.get("kind") == "search" and where:
                return f"walking to {where} to search it"
            return f"walking to {where}" if where else "walking"
        if state == "search":
            return f"searching {where} for {target}" if where else f"looking for {target}"
        if state == "inspect":
            return f"going closer to check a possible {target}"
        if state == "idle":
            return "planning the next move"
        return state

    def progress_numbers(self) -> dict[str, Any]:
        """Live progress: rooms searched / total, distance / budget, time, mass left."""
        pr = self.progress
        searched = pr.get("rooms_searched")
        n_searched = len(searched) if isinstance(searched, list) else None
        total = pr.get("rooms_total") or (len(self.belief) if self.belief else None)
        elapsed = (
            self.mission_t - self.mission_t0
            if self.mission_t is not None and self.mission_t0 is not None
            else None
        )
        entered = pr.get("rooms_entered")
        return {
            "rooms_searched": n_searched,
            "rooms_entered": len(entered) if isinstance(entered, list) else None,
            "rooms_total": total,
            "distance_m": self.distance_m,
            "max_distance_m": pr.get("max_distance_m") or (self.result or {}).get("max_distance_m"),
            "elapsed_s": elapsed,
            "max_time_s": pr.get("max_time_s"),
            "mass_left": pr.get("mass_left"),
        }

    def progress_html(self) -> str:
        """The progress panel: four figures with bars where there is a budget."""
        if self.mission_id is None:
            return ""
        n = self.progress_numbers()

        def bar(frac: float | None, color: str) -> str:
            if frac is None:
                return ""
            pct = max(0.0, min(100.0, 100.0 * frac))
            return (
                "<div style='height:5px;background:#e0e0e0;border-radius:2px'>"
                f"<div style='width:{pct:.0f}%;height:5px;background:{color};"
                "border-radius:2px'></div></div>"
            )

        rows = []
        if n["rooms_total"]:
            entered = n["rooms_entered"]
            e_txt = "?" if entered is None else str(entered)
            s_txt = "?" if n["rooms_searched"] is None else str(n["rooms_searched"])
            frac = None if entered is None else entered / n["rooms_total"]
            rows.append(
                (
                    f"rooms visited <b>{e_txt} / {n['rooms_total']}</b>, "
                    f"searched room by room <b>{s_txt}</b>",
                    bar(frac, "#1565c0"),
                )
            )

        d = n["distance_m"]
        if n["max_distance_m"]:
            rows.append(
                (
                    f"distance walked <b>{d:.0f} m / {n['max_distance_m']:.0f} m</b> budget",
                    bar(d / n["max_distance_m"], "#ef6c00"),
                )
            )
        else:
            rows.append((f"distance walked <b>{d:.0f} m</b>", ""))
        if n["elapsed_s"] is not None:
            e = n["elapsed_s"]
            rows.append((f"time <b>{int(e // 60)}:{int(e % 60):02d}</b> (mission time)", ""))
        if n["mass_left"] is not None:
            rows.append(
                (
                    "probability left in rooms not yet searched "
                    f"<b>{100 * n['mass_left']:.0f} %</b> of the start",
                    bar(n["mass_left"], "#6a1b9a"),
                )
            )
        body = "".join(f"<div style='margin:2px 0'>{t}{b}</div>" for t, b in rows)
        return f"<div id='seek-progress' style='font-size:0.85em'>{body}</div>"

    def result_html(self) -> str:
        """The result banner: found / not found and why in plain words, with SPL."""
        r = self.result
        if r is None:
            return ""
        ok = bool(r.get("success"))
        # The mission's status wins over the executor's outcome: a server stopping cancels
        # the executor, but the mission is `interrupted`, and the reason says why.
        interrupted = self.status == "interrupted"
        cancelled = self.status == "cancelled" or r.get("outcome") == "cancelled"
        why = str(r.get("reason") or self.reason or "")
        if ok:
            head, color = f"FOUND: {self.target or 'the target'}", "#2e7d32"
        elif interrupted:
            head, color = "INTERRUPTED", "#546e7a"
            why = str(self.reason or why)
        elif cancelled:
            head, color = "CANCELLED", "#546e7a"
        else:
            head, color = f"NOT FOUND: {self.target or 'the target'}", "#c62828"
        parts = []
        spl = r.get("spl")
        if isinstance(spl, int | float):
            parts.append(f"SPL {spl:.2f}")
        pl = r.get("path_length")
        spl_ref = r.get("shortest_path_length")
        if isinstance(pl, int | float):
            walked = f"walked {pl:.1f} m"
            if isinstance(spl_ref, int | float):
                walked += f" (shortest possible {spl_ref:.1f} m)"
            parts.append(walked)
        rooms = r.get("rooms_visited")
        if isinstance(rooms, list) and rooms:
            parts.append(f"{len(rooms)} room entries")
        detail = " · ".join(parts)
        why_html = f"<div>{_esc(why[:1].upper() + why[1:])}.</div>" if why else ""
        return (
            f"<div id='seek-result' data-success='{str(ok).lower()}' style='background:{color};"
            "color:white;padding:6px 10px;border-radius:4px'>"
            f"<div style='font-size:1.25em;font-weight:700'>{_esc(head)}</div>"
            f"{why_html}<div style='opacity:0.9'>{_esc(detail)}</div></div>"
        )

    def found_position(self) -> tuple[float, float, float] | None:
        """Where the object found is (the result's found candidate, else a confirmed one)."""
        found = (self.result or {}).get("found")
        if isinstance(found, dict) and isinstance(found.get("position"), list):
            pos = found["position"]
            if len(pos) >= 2:
                return (float(pos[0]), float(pos[1]), float(pos[2]) if len(pos) > 2 else 0.0)
        confirmed = [d for d in self.detections.values() if d.status == "confirmed"]
        return confirmed[-1].position if confirmed else None

    # --- text for the status panel ----------------------------------------------------
    def status_markdown(self) -> str:
        """The mission status panel: status, what the robot does, where, best room."""
        if self.mission_id is None:
            return "**Mission:** none"
        status = self.status.replace("_", " ")  # not_found -> "not found"
        lines = [f"**Mission** `{self.mission_id}`: **{status}**"]
        if self.target:
            lines.append(f"searching for: *{self.target}*")
        doing = self.doing_words()
        if doing and self.result is None:
            lines.append(f"robot: **{doing}**")
        if self.pose is not None:
            yaw_deg = math.degrees(self.pose.yaw)
            where = f" in {self.room_words(self.pose.room)}" if self.pose.room else ""
            lines.append(
                f"position: ({self.pose.x:.1f}, {self.pose.y:.1f}) m, heading {yaw_deg:.0f}°{where}"
            )
        if self.belief and self.result is None:
            best = max(self.belief, key=lambda r: self.belief[r])
            lines.append(f"most likely room: {self.room_words(best)}, P={self.belief[best]:.2f}")
        if self.route and self.result is None:
            lines.append("plan: " + " → ".join(self.room_words(r) for r in self.route))
        if self.result is not None:
            r = self.result
            ok = "found" if r.get("success") else "not found"
            lines.append(f"result: **{ok}**")
        lines.append(f"events: {self.events_applied} (seq {self.last_seq})")
        return "  \n".join(lines)


def _esc(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
