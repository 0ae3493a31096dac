"""Development buildings are apart from every evaluation building."""

from __future__ import annotations

import pytest

from server.bench.sets import DEV_SEED, EVAL_SEEDS, dev_sites, generated_eval_sites


def _fingerprint(site) -> str:  # noqa: ANN001
    return site.to_json(indent=None).replace(site.name, "")


def test_dev_buildings_share_nothing_with_the_evaluation_buildings() -> None:
    dev = dev_sites(12)
    assert len(dev) == 12
    kinds = {k.split("-")[0] for k in dev}
    assert kinds == {"house", "office"}
    dev_prints = {_fingerprint(s) for _, s in dev.values()}
    for seed in (*EVAL_SEEDS, *range(3, 10)):
        for kind in ("house", "office"):
            ev = generated_eval_sites(12, seed, kind)
            assert not set(ev) & set(dev), f"seed {seed}: a dev building name repeats"
            assert not {_fingerprint(s) for _, s in ev.values()} & dev_prints
    assert DEV_SEED not in EVAL_SEEDS


def test_evaluation_refuses_the_dev_seed() -> None:
    with pytest.raises(ValueError, match="dev seed"):
        generated_eval_sites(2, DEV_SEED, "house")
