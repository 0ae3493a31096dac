"""The operator's camera image: a rendered frame, its semantic mask and the detection boxes."""

from __future__ import annotations

import base64
import io

import numpy as np
import pytest

from mission.robot import Detection, Pose2D
from sim.camera_image import CameraFeed, ImageParams, camera_frame, label_color
from sim.world import SimWorld


@pytest.fixture(scope="module")
def demo():  # noqa: ANN201
    from storage.files import load_site_named

    return load_site_named("demo")


def _decode(b64: str) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(base64.b64decode(b64))).convert("RGB"))


def test_frame_boxes_the_detected_object_where_it_is_in_the_image(demo) -> None:
    world = SimWorld.from_site(demo)
    try:
        fe = next(o for o in demo.objects if o.id == "fe-kitchen")
        # Stand 2 m west of it, looking east at it.
        pose = Pose2D(fe.position[0] - 2.0, fe.position[1], 0.0, 0.0, 12.5)
        det = Detection(fe.label, 0.9, fe.position, 12.5, 2.0, 0.0, source_id=fe.id)
        ghost = Detection("chair", 0.5, (0, 0, 0), 12.5, 5.0, 0.0, source_id=None)
        p = ImageParams()
        frame = camera_frame(world, pose, [det, ghost], p)
        rgb, sem = _decode(frame["rgb"]), _decode(frame["semantic"])
        assert rgb.shape == sem.shape == (p.height, p.width, 3)
        assert len(base64.b64decode(frame["rgb"])) < 20_000  # down-scaled, compressed
        # One box (the detection without an object behind it has none), around the middle
        # column of the image, where the object straight ahead is.
        assert [b["object_id"] for b in frame["boxes"]] == [fe.id]
        x0, y0, x1, y1 = frame["boxes"][0]["box"]
        assert x0 < p.width / 2 < x1 and 0 <= y0 < y1 <= p.height
        # Inside the box the semantic image shows the class colour (JPEG: approximately).
        inside = sem[y0:y1, x0:x1].reshape(-1, 3).astype(int)
        want = np.array(label_color(fe.label))
        assert (np.abs(inside - want).sum(axis=1) < 60).mean() > 0.3
        # Looking away (west), the object is out of view: no box.
        away = camera_frame(world, Pose2D(pose.x, pose.y, np.pi, 0.0, 13.0), [det], p)
        assert away["boxes"] == []
    finally:
        world.close()


def test_feed_keeps_to_its_frame_rate(demo) -> None:
    world = SimWorld.from_site(demo)
    now = [0.0]
    try:
        feed = CameraFeed(
            world, lambda: Pose2D(3.0, 3.0, 0.0, 0.0, 0.0), params=ImageParams(fps=2.0),
            clock=lambda: now[0],
        )  # fmt: skip
        got = []
        for _ in range(30):  # 3 s of 10 Hz ticks
            got.append(feed.maybe_frame() is not None)
            now[0] += 0.1
        assert sum(got) == 6 and got[0]
        assert CameraFeed(world, feed.pose, params=ImageParams(fps=0)).maybe_frame() is None
    finally:
        world.close()


def test_a_wall_face_in_the_eye_plane_does_not_freeze_the_renderer() -> None:
    """pybullet's TinyRenderer loops for hours, holding the GIL, when a face lies exactly in
    the camera's eye plane (bullet3 #2297). In the bench's three-room site, standing at
    (x, 1.6) looking -y puts a wall's end face there; a `seek worker` rendering that frame
    froze with SQLite's write lock held and stopped every other process. The frames are
    rendered in a child process: a renderer that holds the GIL cannot be timed out from
    inside, and without the fix the child is killed at the timeout."""
    import os
    import subprocess
    import sys

    code = (
        "import math\n"
        "from server.bench.api import THREE_ROOMS\n"
        "from mission.robot import Pose2D\n"
        "from mission.site import site_from_dict\n"
        "from sim.camera_image import ImageParams, render\n"
        "from sim.world import SimWorld\n"
        "w = SimWorld.from_site(site_from_dict(THREE_ROOMS))\n"
        "for x in (7.0, 8.0, 9.4, 9.5):\n"
        "    for y in (1.6, 2.4):\n"
        "        for yaw in (-math.pi / 2, math.pi / 2, 0.0, math.pi):\n"
        "            rgb, seg = render(w, Pose2D(x, y, yaw), ImageParams())\n"
        "            assert rgb.shape == (144, 192, 3) and (seg >= 0).any()\n"
        "print('ok')\n"
    )
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    env = {**os.environ, "PYTHONPATH": root + os.pathsep + os.environ.get("PYTHONPATH", "")}
    done = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0 and done.stdout.strip().endswith("ok"), done.stderr[-2000:]
