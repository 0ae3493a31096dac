"""Semantic camera: line of sight, range, size, false positives and noise."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mission.robot import Pose2D
from sim.camera import CameraParams, SemanticCamera


def _obj(oid: str, label: str, x: float, y: float, size: float = 0.3) -> dict[str, Any]:
    return {
        "id": oid,
        "label": label,
        "room": "r-a" if x < 6 else "r-b",
        "position": [x, y, 0.5],
        "size": [size, size, size],
    }


def _rate(cam: SemanticCamera, pose: Pose2D, label: str, n: int = 300) -> float:
    return sum(any(d.label == label for d in cam.observe(pose)) for _ in range(n)) / n


def test_a_wall_blocks_a_detection(make_world, two_rooms) -> None:
    # Object in room b behind the wall x = 6 (the door is at y = 3.2, far from the sight line).
    world = make_world(
        two_rooms([_obj("fe", "fire extinguisher", 8.0, 1.0, 0.4)]), robot_model="box"
    )
    cam = SemanticCamera(world, CameraParams(confusions=()), seed=1)
    behind_wall = Pose2D(4.0, 1.0, 0.0)  # 4 m away, in view, but the wall is in between
    same_room = Pose2D(10.0, 1.0, math.pi)  # 2 m away, same room
    assert cam.visibility(behind_wall) == []
    assert _rate(cam, behind_wall, "fire extinguisher") == 0.0
    assert _rate(cam, same_room, "fire extinguisher") > 0.8


def test_seen_through_an_open_door(make_world, two_rooms) -> None:
    world = make_world(
        two_rooms([_obj("fe", "fire extinguisher", 8.0, 3.2, 0.4)]), robot_model="box"
    )
    cam = SemanticCamera(world, CameraParams(confusions=()), seed=2)
    assert cam.visibility(Pose2D(4.0, 3.2, 0.0))
    assert _rate(cam, Pose2D(4.0, 3.2, 0.0), "fire extinguisher") > 0.3


def test_objects_hide_each_other(make_world, two_rooms) -> None:
    objs = [
        _obj("big", "refrigerator", 3.0, 2.0, 1.0),
        _obj("fe", "fire extinguisher", 5.0, 2.0, 0.2),
    ]
    world = make_world(two_rooms(objs), robot_model="box")
    cam = SemanticCamera(world, CameraParams(confusions=()), seed=3)
    vis = {cam._objects[i].id for i, _r, _f in cam.visibility(Pose2D(1.0, 2.0, 0.0))}
    assert "big" in vis and "fe" not in vis


def test_range_matters(make_world, two_rooms) -> None:
    world = make_world(
        two_rooms([_obj("fe", "fire extinguisher", 11.5, 2.0, 0.3)]), robot_model="box"
    )
    cam = SemanticCamera(world, CameraParams(confusions=()), seed=4)
    near = _rate(cam, Pose2D(10.0, 2.0, 0.0), "fire extinguisher")
    far = _rate(cam, Pose2D(6.5, 2.0, 0.0), "fire extinguisher")
    assert near > far + 0.3
    out_of_range = SemanticCamera(world, CameraParams(confusions=(), max_range_m=3.0), seed=4)
    assert _rate(out_of_range, Pose2D(6.5, 2.0, 0.0), "fire extinguisher") == 0.0


def test_size_matters(make_world, two_rooms) -> None:
    objs = [_obj("big", "box", 11.0, 1.0, 0.6), _obj("small", "coffee mug", 11.0, 3.0, 0.06)]
    world = make_world(two_rooms(objs), robot_model="box")
    cam = SemanticCamera(world, CameraParams(confusions=()), seed=5)
    pose = Pose2D(7.0, 2.0, 0.0)
    assert _rate(cam, pose, "box") > _rate(cam, pose, "coffee mug") + 0.3


def test_field_of_view(make_world, two_rooms) -> None:
    world = make_world(two_rooms([_obj("fe", "fire extinguisher", 3.0, 2.0)]), robot_model="box")
    cam = SemanticCamera(world, CameraParams(confusions=(), fov_deg=90.0), seed=6)
    assert _rate(cam, Pose2D(1.0, 2.0, 0.0), "fire extinguisher") > 0.8
    assert _rate(cam, Pose2D(1.0, 2.0, math.pi), "fire extinguisher") == 0.0


def test_confusable_class_gives_false_positives(make_world, two_rooms) -> None:
    world = make_world(two_rooms([_obj("bin", "trash can", 3.0, 2.0, 0.4)]), robot_model="box")
    cam = SemanticCamera(
        world, CameraParams(confusions=(("trash can", "fire extinguisher", 0.3),)), seed=7
    )
    dets = [d for _ in range(400) for d in cam.observe(Pose2D(1.0, 2.0, 0.0))]
    fps = [d for d in dets if d.label == "fire extinguisher"]
    tps = [d for d in dets if d.label == "trash can"]
    assert 0.2 < len(fps) / 400 < 0.4
    assert all(d.source_id == "bin" for d in fps)
    # False positives score lower on average than true detections.
    assert np.mean([d.confidence for d in fps]) < np.mean([d.confidence for d in tps]) - 0.1


def test_position_noise_grows_with_distance(make_world, two_rooms) -> None:
    world = make_world(two_rooms([_obj("o", "box", 11.5, 2.0, 0.5)]), robot_model="box")
    cam = SemanticCamera(world, CameraParams(confusions=(), sigma_per_m=0.1), seed=8)

    def spread(pose: Pose2D) -> float:
        xs = [d.position for _ in range(300) for d in cam.observe(pose)]
        return float(np.std(np.array(xs)[:, 1]))

    assert spread(Pose2D(6.5, 2.0, 0.0)) > 2.0 * spread(Pose2D(10.5, 2.0, 0.0))


def test_observations_are_reproducible_with_a_seed(make_world, two_rooms) -> None:
    world = make_world(two_rooms([_obj("o", "box", 3.0, 2.0)]), robot_model="box")
    a = SemanticCamera(world, seed=11)
    b = SemanticCamera(world, seed=11)
    pose = Pose2D(1.0, 2.0, 0.0)
    assert [a.observe(pose) for _ in range(20)] == [b.observe(pose) for _ in range(20)]


@settings(max_examples=60, deadline=None)
@given(
    r1=st.floats(0.2, 8.0), r2=st.floats(0.2, 8.0), s=st.floats(0.02, 2.0), v=st.floats(0.0, 1.0)
)
def test_p_detect_is_a_probability_falling_with_range(
    r1: float, r2: float, s: float, v: float
) -> None:
    p = CameraParams()
    lo, hi = sorted((r1, r2))
    assert 0.0 <= p.p_detect(hi, s, v) <= p.p_detect(lo, s, v) <= p.p_detect_max
    assert p.p_detect(lo, s / 2, v) <= p.p_detect(lo, s, v)
    assert p.sigma(hi) >= p.sigma(lo) > 0


def test_params_are_frozen() -> None:
    with pytest.raises(AttributeError):
        CameraParams().fov_deg = 10.0  # type: ignore[misc]
