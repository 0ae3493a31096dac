"""Camera images for the operator: the robot's view rendered, down-scaled and JPEG-encoded.

`camera_frame(world, pose, detections)` renders one TinyRenderer frame from the robot's
camera (RGB and pybullet's segmentation mask in the same call), colours the mask by object
class into a semantic image, boxes the objects this frame's detections came from (the box
is the object's pixels in the mask, so a box is drawn only where the object is in view),
and returns a JSON-safe `camera` event payload with both images as base64 JPEG.

`CameraFeed` rate-limits that to `ImageParams.fps` of wall-clock time for a running
mission: `maybe_frame(pose)` returns a payload when one is due, else None.
"""

from __future__ import annotations

import base64
import hashlib
import io
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mission.robot import Detection, Pose2D
from sim.world import SimWorld, camera_eye_target

BACKGROUND_RGB = (40, 44, 52)
WALL_RGB = (170, 170, 170)
FLOOR_RGB = (90, 96, 110)
STRUCTURE_RGB = (130, 130, 130)  # anything else that is not an object (the robot, doors)


@dataclass(frozen=True)
class ImageParams:
    """The operator's camera feed.

    - `width` 192, `height` 144: small enough that one frame is ~5 kB of JPEG (each frame
      is a stored event) and TinyRenderer takes ~50 ms for it on one CPU core.
    - `fov_deg` 70: the front camera's horizontal view (the semantic camera's 180 deg
      detection field is three cameras; the operator sees the front one).
    - `fps` 1.5 wall-clock frames per second (the issue asks for at least 1).
    - `jpeg_quality` 70.
    """

    width: int = 192
    height: int = 144
    fov_deg: float = 70.0
    fps: float = 1.5
    jpeg_quality: int = 70


def label_color(label: str) -> tuple[int, int, int]:
    """A stable, saturated colour per object class (the same label: the same colour)."""
    h = hashlib.sha1(label.strip().lower().encode()).digest()
    hue = h[0] / 255.0
    # HSV with full saturation and high value, converted by hand (no colorsys import cost).
    i = int(hue * 6) % 6
    f = hue * 6 - int(hue * 6)
    v, p, q, t = 1.0, 0.15, 1.0 - 0.85 * f, 0.15 + 0.85 * f
    r, g, b = [(v, t, p), (q, v, p), (p, v, t), (p, q, v), (t, p, v), (v, p, q)][i]
    return (round(255 * r), round(255 * g), round(255 * b))


def jpeg_base64(image: np.ndarray, quality: int) -> str:
    """An (H, W, 3) uint8 image as base64 JPEG text."""
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(image).save(buf, format="JPEG", quality=quality)
    return base64.b64encode(buf.getvalue()).decode("ascii")


def render(world: SimWorld, pose: Pose2D, params: ImageParams) -> tuple[np.ndarray, np.ndarray]:
    """RGB (H, W, 3) uint8 and the segmentation mask (H, W) of body ids (-1: nothing)."""
    import pybullet as pb

    c = world.client
    w, h = params.width, params.height
    eye, target = camera_eye_target(pose, world.params.camera_height)
    view = c.computeViewMatrix(eye, target, (0, 0, 1))
    proj = c.computeProjectionMatrixFOV(params.fov_deg, w / h, 0.05, 30.0)
    img = c.getCameraImage(w, h, view, proj, renderer=pb.ER_TINY_RENDERER)
    rgba = np.reshape(np.asarray(img[2], dtype=np.uint8), (h, w, 4))
    seg = np.reshape(np.asarray(img[4], dtype=np.int64), (h, w))
    return rgba[:, :, :3].copy(), seg


def semantic_image(world: SimWorld, seg: np.ndarray) -> np.ndarray:
    """The mask coloured by object class; walls light, floors dark grey, space darker."""
    out = np.empty(seg.shape + (3,), dtype=np.uint8)
    out[:] = BACKGROUND_RGB
    out[seg >= 0] = STRUCTURE_RGB
    out[np.isin(seg, world.wall_bodies)] = WALL_RGB
    out[np.isin(seg, world.floor_bodies)] = FLOOR_RGB
    for body in np.unique(seg):
        obj = world.object_bodies.get(int(body))
        if obj is not None:
            out[seg == body] = label_color(obj.label)
    return out


def boxes(
    world: SimWorld, seg: np.ndarray, detections: Sequence[Detection]
) -> list[dict[str, Any]]:
    """Pixel boxes [x0, y0, x1, y1] of the objects behind `detections` that are in view.

    The box carries what the detector reported (its label may be a confusion, e.g. a red
    bin reported as a fire extinguisher), not the object's true class.
    """
    body_of = {o.id: b for b, o in world.object_bodies.items()}
    out: list[dict[str, Any]] = []
    seen: set[str] = set()
    for d in sorted(detections, key=lambda d: -d.confidence):
        if d.source_id is None or d.source_id in seen or d.source_id not in body_of:
            continue
        ys, xs = np.nonzero(seg == body_of[d.source_id])
        if len(xs) == 0:
            continue  # detected by a side camera: not in the front image
        seen.add(d.source_id)
        out.append(
            {
                "label": d.label,
                "confidence": round(float(d.confidence), 3),
                "object_id": d.source_id,
                "box": [int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1],
            }
        )
    return out


def camera_frame(
    world: SimWorld,
    pose: Pose2D,
    detections: Sequence[Detection] = (),
    params: ImageParams | None = None,
) -> dict[str, Any]:
    """One `camera` event payload: both images as base64 JPEG, the detection boxes."""
    p = params or ImageParams()
    rgb, seg = render(world, pose, p)
    return {
        "t": pose.t,
        "width": p.width,
        "height": p.height,
        "format": "jpeg",
        "rgb": jpeg_base64(rgb, p.jpeg_quality),
        "semantic": jpeg_base64(semantic_image(world, seg), p.jpeg_quality),
        "boxes": boxes(world, seg, detections),
        "pose": {"x": pose.x, "y": pose.y, "yaw": pose.yaw},
    }


class CameraFeed:
    """Frames at most `params.fps` per wall-clock second; call `maybe_frame` every tick."""

    def __init__(
        self,
        world: SimWorld,
        pose: Callable[[], Pose2D],
        detections: Callable[[], Sequence[Detection]] = lambda: (),
        params: ImageParams | None = None,
        clock: Callable[[], float] = time.monotonic,
    ):
        self.world = world
        self.pose = pose
        self.detections = detections
        self.params = params or ImageParams()
        self.clock = clock
        self._last: float | None = None
        self.frames = 0

    def maybe_frame(self) -> dict[str, Any] | None:
        if self.params.fps <= 0:
            return None
        now = self.clock()
        if self._last is not None and now - self._last < 1.0 / self.params.fps:
            return None
        self._last = now
        self.frames += 1
        return camera_frame(self.world, self.pose(), self.detections(), self.params)


def camera_event_hooks(
    publish: Callable[[str, dict[str, Any]], None], params: ImageParams | None = None
) -> tuple[Callable[[Any, Any], None], Callable[[str, dict[str, Any]], None]]:
    """`(on_world, on_event)` for `run_sim_mission`: every event goes to `publish`, and
    after a `pose` event a `camera` event follows when one is due (the pose goes out
    first, so the image never delays the robot on the operator's screen)."""
    feeds: list[CameraFeed] = []

    def on_world(world: SimWorld, robot: Any) -> None:
        feeds.append(CameraFeed(world, robot.pose, robot.recent_detections, params))

    def on_event(type_: str, payload: dict[str, Any]) -> None:
        publish(type_, payload)
        if type_ == "pose" and feeds:
            frame = feeds[-1].maybe_frame()
            if frame is not None:
                publish("camera", frame)

    return on_world, on_event
