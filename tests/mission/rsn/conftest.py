"""Fixtures for the pure RSN: a small network on the encoder-free trigram encoder."""

from __future__ import annotations

from pathlib import Path

import pytest

from mission.rsn.dataset import ObjectRecord, parse_jsonl
from mission.rsn.encoder import CharTrigramEncoder
from mission.rsn.mlp import TrainParams
from mission.rsn.network import RelationalSemanticNetwork
from mission.rsn.training import FitResult, fit

DATA = Path(__file__).resolve().parents[3] / "mission" / "rsn" / "data"


@pytest.fixture(scope="session")
def train_records() -> list[ObjectRecord]:
    return parse_jsonl((DATA / "train.jsonl").read_text(), "train.jsonl")


@pytest.fixture(scope="session")
def heldout_records() -> list[ObjectRecord]:
    return parse_jsonl((DATA / "heldout.jsonl").read_text(), "heldout.jsonl")


@pytest.fixture(scope="session")
def trigram_fit(train_records: list[ObjectRecord]) -> FitResult:
    return fit(
        CharTrigramEncoder(), train_records, TrainParams(hidden=(128, 64, 32), epochs=300, seed=0)
    )


@pytest.fixture(scope="session")
def trigram_rsn(trigram_fit: FitResult) -> RelationalSemanticNetwork:
    return trigram_fit.network(CharTrigramEncoder(), "similarity")
