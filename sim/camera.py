"""A semantic camera: simulated object detections with misses, false positives and noise.

The observation model follows the semantic sensor model of Atanasov et al. (2016,
"Localization from semantic observations via the matrix permanent"), which the paper uses
to simulate detection in its Gazebo study: an object can be detected only inside the field
of view and range and with a line of sight; the detection probability falls with distance
and with small apparent size; the detector reports a class (sometimes a confusable one), a
confidence score, and a position whose noise grows with distance.

Line of sight is tested with `rayTestBatch` from the camera to a few points of each object
(centre and the top/side midpoints): the visible fraction of those rays scales the
detection probability, so a wall hides an object completely and clutter partially.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from mission.robot import Detection, Pose2D
from sim.world import SimWorld

DEFAULT_CONFUSIONS: tuple[tuple[str, str, float], ...] = (
    ("trash can", "fire extinguisher", 0.15),
    ("fire alarm", "fire extinguisher", 0.15),
    ("fire alarm pull station", "fire extinguisher", 0.10),
    ("red bin", "fire extinguisher", 0.25),
    ("cup", "coffee mug", 0.25),
    ("bottle", "coffee mug", 0.10),
    ("monitor", "laptop", 0.10),
    ("stool", "chair", 0.15),
)


@dataclass(frozen=True)
class CameraParams:
    """Parameters of the semantic camera (defaults after Atanasov et al. 2016, tuned to a
    Spot-like robot with three body cameras as in the paper's hardware).

    - `fov_deg` 180: horizontal field of view (front and side cameras together).
    - `min_range_m` 0.2, `max_range_m` 8.0: nothing is detected outside this range.
    - `p_detect_max` 0.95: detection probability of a large, close, fully visible object.
    - `range_half_m` 5.0, `range_width_m` 1.0: detection probability falls logistically
      with range, halving at `range_half_m` (the width sets how sharply).
    - `size_ref_rad` 0.06: apparent size (largest side / range, radians) at which the size
      factor is 1 - 1/e; small or far objects are detected less often.
    - `confidence_lo` 0.55 .. `confidence_hi` 0.95: mean score of a true detection, rising
      linearly with its detection probability; `confidence_std` 0.08 around it;
      `confidence_mean_fp` 0.45 for a confusion (false positive).
    - `confusions`: (true class, reported class, probability that a detection of an object
      of the true class is reported as the other one). A confusion needs a detection: per
      frame it happens with `p_detect` x that probability, so it falls with range, size and
      occlusion as true detections do (the mission's `SensorModel` assumes the same).
    - `clutter_fp_rate` 0.0: per-frame probability of a spurious detection of a random class
      in `clutter_labels` somewhere in view (off by default; tests turn it on).
    - `sigma0_m` 0.05, `sigma_per_m` 0.04: position noise standard deviation,
      sigma(r) = sigma0 + sigma_per_m * r, isotropic in x, y (half in z).
    - `rays_per_object` 5: line-of-sight rays per object.
    """

    fov_deg: float = 180.0
    min_range_m: float = 0.2
    max_range_m: float = 8.0
    p_detect_max: float = 0.95
    range_half_m: float = 5.0
    range_width_m: float = 1.0
    size_ref_rad: float = 0.06
    confidence_lo: float = 0.55
    confidence_hi: float = 0.95
    confidence_std: float = 0.08
    confidence_mean_fp: float = 0.45
    confusions: tuple[tuple[str, str, float], ...] = DEFAULT_CONFUSIONS
    clutter_fp_rate: float = 0.0
    clutter_labels: tuple[str, ...] = ()
    sigma0_m: float = 0.05
    sigma_per_m: float = 0.04
    rays_per_object: int = 5

    def range_factor(self, r: float) -> float:
        """Detection probability factor of range r (logistic fall-off, 0 outside range)."""
        if r < self.min_range_m or r > self.max_range_m:
            return 0.0
        return 1.0 / (1.0 + math.exp((r - self.range_half_m) / self.range_width_m))

    def size_factor(self, largest_side_m: float, r: float) -> float:
        """Detection probability factor of apparent size (largest side over range)."""
        angular = largest_side_m / max(r, 1e-3)
        return 1.0 - math.exp(-angular / self.size_ref_rad)

    def p_detect(self, r: float, largest_side_m: float, visible_fraction: float = 1.0) -> float:
        """Probability of detecting an object at range r, of that size, that visible."""
        return (
            self.p_detect_max
            * self.range_factor(r)
            * self.size_factor(largest_side_m, r)
            * max(0.0, min(1.0, visible_fraction))
        )

    def sigma(self, r: float) -> float:
        """Position noise standard deviation (m) at range r."""
        return self.sigma0_m + self.sigma_per_m * r


def detector_vocabulary(object_labels: Iterable[str], params: CameraParams) -> list[str]:
    """The class list this simulated detector reports: the labels of the world's objects
    (as a real detector's class list), the classes they can be confused with, and the
    clutter labels. The mission resolves its target against this list."""
    labels = dict.fromkeys(lbl for lbl in object_labels if lbl.strip())
    present = {lbl.strip().lower() for lbl in labels}
    for true, reported, _p in params.confusions:
        if true.strip().lower() in present:
            labels.setdefault(reported)
    for lbl in params.clutter_labels if params.clutter_fp_rate > 0 else ():
        labels.setdefault(lbl)
    return list(labels)


class SemanticCamera:
    """Detections of the objects of a `SimWorld` from a robot pose, with a seeded RNG."""

    def __init__(self, world: SimWorld, params: CameraParams | None = None, seed: int = 0):
        self.world = world
        self.params = params or CameraParams()
        self.rng = np.random.default_rng(seed)
        objs = list(world.object_bodies.items())
        self._bodies = np.array([b for b, _ in objs], dtype=int)
        self._objects = [o for _, o in objs]
        self._pos = np.array([o.position for o in self._objects], dtype=float).reshape(-1, 3)
        self._size = np.array([o.size for o in self._objects], dtype=float).reshape(-1, 3)
        self._confusions: dict[str, list[tuple[str, float]]] = {}
        for true, reported, p in self.params.confusions:
            self._confusions.setdefault(true.strip().lower(), []).append((reported, p))

    def vocabulary(self) -> list[str]:
        """The class list this detector reports (`detector_vocabulary`)."""
        return detector_vocabulary((o.label for o in self._objects), self.params)

    def _eye(self, pose: Pose2D) -> np.ndarray:
        return np.array([pose.x, pose.y, pose.z + self.world.params.camera_height])

    def visibility(self, pose: Pose2D) -> list[tuple[int, float, float]]:
        """(object index, range, visible fraction) of objects in FOV and range with a clear ray."""
        p = self.params
        if len(self._objects) == 0:
            return []
        eye = self._eye(pose)
        d = self._pos - eye
        r = np.linalg.norm(d[:, :2], axis=1)
        bearing = np.arctan2(d[:, 1], d[:, 0]) - pose.yaw
        bearing = (bearing + np.pi) % (2 * np.pi) - np.pi
        half_fov = math.radians(p.fov_deg) / 2
        cand = np.nonzero(
            (r >= p.min_range_m) & (r <= p.max_range_m) & (np.abs(bearing) <= half_fov)
        )[0]
        if len(cand) == 0:
            return []
        starts, ends, owner = [], [], []
        for i in cand:
            for q in self._sample_points(int(i), eye):
                starts.append(eye)
                ends.append(q)
                owner.append(int(i))
        hits = self.world.ray_cast(np.array(starts), np.array(ends))
        seen: dict[int, int] = {}
        total: dict[int, int] = {}
        for i, (body, _frac, _pos) in zip(owner, hits, strict=True):
            total[i] = total.get(i, 0) + 1
            if body == int(self._bodies[i]):
                seen[i] = seen.get(i, 0) + 1
        out = []
        for i in cand:
            k = int(i)
            frac = seen.get(k, 0) / total[k]
            if frac > 0:
                out.append((k, float(r[k]), frac))
        return out

    def _sample_points(self, i: int, eye: np.ndarray) -> list[np.ndarray]:
        """Points on object i facing the eye: centre, top, bottom and the two sides.

        Each is pulled 1 cm inside the box so the ray ends in the object when it is clear.
        """
        c = self._pos[i]
        half = self._size[i] / 2
        to_eye = eye[:2] - c[:2]
        n = float(np.linalg.norm(to_eye))
        side = np.array([-to_eye[1], to_eye[0]]) / n if n > 1e-9 else np.array([1.0, 0.0])
        limits = [h / abs(s) for h, s in zip(half[:2], side, strict=True) if abs(s) > 1e-9]
        lateral = 0.8 * float(min(limits)) if limits else 0.0
        pts = [
            c.copy(),
            c + np.array([0, 0, 0.8 * half[2]]),
            c - np.array([0, 0, 0.8 * half[2]]),
            c + np.array([side[0] * lateral, side[1] * lateral, 0]),
            c - np.array([side[0] * lateral, side[1] * lateral, 0]),
        ]
        return pts[: max(1, self.params.rays_per_object)]

    def observe(self, pose: Pose2D) -> list[Detection]:
        """One frame of detections from `pose` (random: seeded by the camera's RNG)."""
        p = self.params
        out: list[Detection] = []
        eye = self._eye(pose)
        for i, r, frac in self.visibility(pose):
            obj = self._objects[i]
            pd = p.p_detect(r, float(self._size[i].max()), frac)
            # Detected first, then classified (Atanasov et al.: the class confusion applies
            # to a detection): a look-alike is as hard to detect far away, small or half
            # hidden as the real thing, so a confusion happens with p_detect x p_confusion
            # per frame. (Before issue 16 a confusion skipped the detection draw: a trash
            # can at 7.6 m was reported as a fire extinguisher in 15 % of frames while a
            # real one there is detected in ~5 %.)
            if self.rng.random() >= pd:
                continue
            label = obj.label
            confused = False
            for reported, pc in self._confusions.get(obj.label.strip().lower(), []):
                if self.rng.random() < pc:
                    label, confused = reported, True
                    break
            if confused:
                mean = p.confidence_mean_fp
            else:
                q = pd / p.p_detect_max if p.p_detect_max > 0 else 0.0
                mean = p.confidence_lo + (p.confidence_hi - p.confidence_lo) * q
            conf = float(np.clip(self.rng.normal(mean, p.confidence_std), 0.01, 0.99))
            out.append(self._detection(label, conf, self._pos[i], r, pose, eye, obj.id))
        if p.clutter_fp_rate > 0 and p.clutter_labels and self.rng.random() < p.clutter_fp_rate:
            rr = float(self.rng.uniform(1.0, min(p.max_range_m, 5.0)))
            bb = float(self.rng.uniform(-1, 1) * math.radians(p.fov_deg) / 2)
            pos = np.array(
                [
                    pose.x + rr * math.cos(pose.yaw + bb),
                    pose.y + rr * math.sin(pose.yaw + bb),
                    pose.z + 0.5,
                ]
            )
            label = str(self.rng.choice(list(p.clutter_labels)))
            conf = float(
                np.clip(self.rng.normal(p.confidence_mean_fp, p.confidence_std), 0.01, 0.99)
            )
            out.append(self._detection(label, conf, pos, rr, pose, eye, None))
        return out

    def _detection(
        self,
        label: str,
        conf: float,
        true_pos: np.ndarray,
        r: float,
        pose: Pose2D,
        eye: np.ndarray,
        source_id: str | None,
    ) -> Detection:
        s = self.params.sigma(r)
        noise = self.rng.normal(0.0, 1.0, 3) * np.array([s, s, s / 2])
        pos = true_pos + noise
        return Detection(
            label=label,
            confidence=conf,
            position=(float(pos[0]), float(pos[1]), float(pos[2])),
            t=pose.t,
            range_m=float(r),
            bearing=pose.bearing_to(float(true_pos[0]), float(true_pos[1])),
            source_id=source_id,
        )
