"""Semantic camera: line of sight, range, size, false positives, noise, upper floors."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mission.robot import Pose2D
from mission.site import site_from_dict
from sim.camera import CameraParams, SemanticCamera
from sim.world import SimWorld, WorldParams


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


def _long_room(
    objects: list[dict[str, Any]], elevations: tuple[float, ...] = (0.0,)
) -> dict[str, Any]:
    """One 12 x 4 m room per floor at the given elevations (2.8 m high), objects as given."""
    return {
        "schema": "seek.site/v1",
        "name": "long room",
        "floors": [
            {"id": f"F{k}", "elevation": z, "height": 2.8} for k, z in enumerate(elevations)
        ],
        "rooms": [
            {
                "id": f"r-{k}",
                "label": "kitchen",
                "floor": f"F{k}",
                "polygon": [[0, 0], [12, 0], [12, 4], [0, 4]],
            }
            for k in range(len(elevations))
        ],
        "connections": [
            {"rooms": [f"r-{k}", f"r-{k + 1}"], "length": 8.0, "kind": "stairs"}
            for k in range(len(elevations) - 1)
        ],
        "objects": objects,
    }


def _box(oid: str, label: str, x: float, y: float, z: float, room: str = "r-0") -> dict[str, Any]:
    """A fire-extinguisher-sized box (0.35 x 0.35 x 0.6 m) centred at (x, y, z)."""
    return {
        "id": oid,
        "label": label,
        "room": room,
        "position": [x, y, z],
        "size": [0.35, 0.35, 0.6],
    }


def test_a_far_look_alike_is_reported_as_the_target_less_often_than_a_real_one(
    make_world,
) -> None:
    """Issue 16: a trash can 7.6 m away was reported as a fire extinguisher in 15 % of the
    frames (the confusion skipped the detection draw) while a real extinguisher there is
    detected in ~5 %; three such frames confirmed the trash can. A confusion needs a
    detection: per frame it happens with p_detect x p_confusion."""
    objs = [
        _box("bin", "trash can", 8.5, 1.0, 0.3),
        _box("fe", "fire extinguisher", 8.5, 3.0, 0.3),
    ]
    world = make_world(_long_room(objs), robot_model="box")
    pc = 0.15
    cam = SemanticCamera(
        world, CameraParams(confusions=(("trash can", "fire extinguisher", pc),)), seed=21
    )
    pose = Pose2D(1.0, 2.0, 0.0)
    vis = {cam._objects[i].id: (r, f) for i, r, f in cam.visibility(pose)}
    assert set(vis) == {"bin", "fe"}
    n = 2000
    fp = tp = 0
    for _ in range(n):
        for d in cam.observe(pose):
            if d.label == "fire extinguisher":
                fp += d.source_id == "bin"
                tp += d.source_id == "fe"
    r, f = vis["bin"]
    expected = pc * cam.params.p_detect(r, 0.6, f)  # ~0.008 at 7.6 m
    assert fp / n < tp / n
    assert abs(fp / n - expected) <= 4 * math.sqrt(expected * (1 - expected) / n) + 1e-3


def test_a_close_look_alike_is_still_confused(make_world) -> None:
    """Close by, a confusion keeps its rate (p_detect ~0.9 there): the fix only scales it."""
    world = make_world(_long_room([_box("bin", "trash can", 2.5, 2.0, 0.3)]), robot_model="box")
    cam = SemanticCamera(
        world, CameraParams(confusions=(("trash can", "fire extinguisher", 0.3),)), seed=22
    )
    pose = Pose2D(1.0, 2.0, 0.0)
    [(_i, r, f)] = cam.visibility(pose)
    n = 1500
    fp = sum(d.label == "fire extinguisher" for _ in range(n) for d in cam.observe(pose))
    expected = 0.3 * cam.params.p_detect(r, 0.6, f)
    assert expected > 0.25
    assert abs(fp / n - expected) <= 4 * math.sqrt(expected * (1 - expected) / n)


@settings(max_examples=8, deadline=None)
@given(elevation=st.floats(2.9, 40.0), x=st.floats(3.0, 7.5), y=st.floats(0.6, 3.4))
def test_an_object_on_an_upper_floor_is_localised_in_its_own_frame(
    elevation: float, x: float, y: float
) -> None:
    """Issue 16's other suspects: the camera frame on a floor above 0 (its eye at the floor's
    z + camera height), the slab between floors, and a look-alike straight below. A robot
    on the upper floor detects only the upper object, and the mean of its detections is the
    object's world position (x, y and z) within the noise."""
    objs = [
        _box("up", "fire extinguisher", x, y, elevation + 0.3, room="r-1"),
        _box("down", "fire extinguisher", x, y, 0.3, room="r-0"),
    ]
    world = SimWorld.from_site(
        site_from_dict(_long_room(objs, (0.0, elevation))), WorldParams(robot_model="box")
    )
    try:
        cam = SemanticCamera(world, CameraParams(confusions=()), seed=23)
        pose = Pose2D(1.0, 2.0, math.atan2(y - 2.0, x - 1.0), elevation)
        dets = [d for _ in range(200) for d in cam.observe(pose)]
        assert dets and {d.source_id for d in dets} == {"up"}
        mean = np.mean([d.position for d in dets], axis=0)
        r = math.hypot(x - 1.0, y - 2.0)
        bound = 4 * cam.params.sigma(r) / math.sqrt(len(dets)) + 1e-6
        assert np.all(np.abs(mean - np.array([x, y, elevation + 0.3])) <= bound)
        assert all(abs(d.range_m - r) < 1e-6 for d in dets)
    finally:
        world.close()
