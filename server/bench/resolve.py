"""`seek bench resolve`: the target resolver's accuracy and the time one resolution takes.

- Validation: the shipped `validation` list over the development vocabulary (RSN objects,
  aliases and the object labels of the generated `dev` buildings, `mission.generate`);
  `--fit` re-chooses threshold and margin on it (`mission.vocabulary.fit_params`) and says
  whether they match the defaults in `ResolverParams`.
- Test: the `test` list over the demo office's detector vocabulary, with the defaults,
  reported only (nothing is chosen on it).
- Time: each test text resolved cold (the encoder runs) and warm (its embedding cached,
  every score computed again), median and p95 in ms; a repeated text is answered from
  the resolver's cache.
"""

from __future__ import annotations

import statistics
import time
from typing import Any


def _pct(xs: list[float], q: float) -> float:
    s = sorted(xs)
    return s[min(len(s) - 1, int(round(q * (len(s) - 1))))]


def run(fit: bool = True) -> dict[str, Any]:
    from mission.generate import PLACEMENT_TABLE
    from mission.vocabulary import ResolverParams, accuracy, fit_params
    from sim.camera import CameraParams, detector_vocabulary
    from storage.files import load_site_named
    from storage.vocabulary_store import load_cases, load_resolver

    t0 = time.perf_counter()
    base = load_resolver()
    load_s = time.perf_counter() - t0
    dev_labels = sorted({p.label for rows in PLACEMENT_TABLE.values() for p in rows})
    dev = base.with_detector(detector_vocabulary(dev_labels, CameraParams()))
    val = load_cases("validation")
    defaults = ResolverParams()
    out: dict[str, Any] = {"load_s": round(load_s, 2), "defaults": vars(defaults).copy()}
    if fit:
        chosen, _ = fit_params(dev, val)
        out["fit"] = {"threshold": chosen.threshold, "margin": chosen.margin}
        out["defaults_match_fit"] = (
            abs(chosen.threshold - defaults.threshold) < 1e-9
            and abs(chosen.margin - defaults.margin) < 1e-9
        )
    acc_v, res_v = accuracy(dev, val, defaults)
    demo = load_site_named("demo")
    demo_r = base.with_detector(
        detector_vocabulary((o.label for o in demo.objects), CameraParams())
    )
    test = load_cases("test")
    acc_t, res_t = accuracy(demo_r, test, defaults)

    def wrong(rows: list[Any]) -> list[dict[str, Any]]:
        return [
            {"text": c.text, "expect": list(c.expect), "got": r.cls, "method": r.method,
             "ambiguous": r.ambiguous, "confidence": round(r.confidence, 3)}
            for c, r in rows if not c.correct(r)
        ]  # fmt: skip

    out["validation"] = {"n": len(val), "accuracy": round(acc_v, 4), "wrong": wrong(res_v)}
    out["test"] = {"n": len(test), "accuracy": round(acc_t, 4), "wrong": wrong(res_t)}
    from mission.vocabulary import TargetResolver
    from storage.rsn_store import load_rsn

    # cold: the encoder runs for every text (no embedding cache); the forms' embeddings
    # are those already computed (a server computes them once per process)
    uncached = TargetResolver(demo_r.classes, load_rsn().encoder.encode, defaults, demo_r._vecs)
    cold, warm, cold_enc, cold_words = [], [], [], []
    for c in test:
        t = time.perf_counter()
        got = uncached.resolve(c.text)
        cold.append((time.perf_counter() - t) * 1000)
        # exact names and aliases never run the encoder; every other text does
        (cold_words if got.method in ("exact", "alias") else cold_enc).append(cold[-1])
        demo_r.resolve(c.text)  # embeds the text (cached from now on)
        t = time.perf_counter()
        demo_r._resolve(c.text, None)  # every score again, the embedding from the cache
        warm.append((time.perf_counter() - t) * 1000)
    out["resolve_ms"] = {
        "cold_median": round(statistics.median(cold), 2),
        "cold_p95": round(_pct(cold, 0.95), 2),
        "warm_median": round(statistics.median(warm), 2),
        "warm_p95": round(_pct(warm, 0.95), 2),
        "n": len(cold),
        "encoder_median": round(statistics.median(cold_enc), 2) if cold_enc else None,
        "encoder_p95": round(_pct(cold_enc, 0.95), 2) if cold_enc else None,
        "encoder_n": len(cold_enc),
        "words_median": round(statistics.median(cold_words), 3) if cold_words else None,
        "words_n": len(cold_words),
    }
    t = time.perf_counter()
    base.with_detector([o.label for o in demo.objects])
    out["site_vocabulary_ms"] = round((time.perf_counter() - t) * 1000, 1)
    return out
