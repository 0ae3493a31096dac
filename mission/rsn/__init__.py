"""The Relational Semantic Network (paper section V.B, Appendix C).

Where is an object likely to be, for any object name and any room label, on a CPU and
offline: a text encoder (`encoder`), an MLP from the embedding to 27 Matterport3D room
types plus P(seen on entry) (`mlp`), a mapping of free-text room labels to those types
(`labels`), and the naive-Bayes posterior per room (`posterior`, on `mission.belief`).
The distilled training and held-out data live in `data/` (see its README). Loading the
encoder and the checkpoint is I/O and lives in `storage.rsn_store`.
"""

from __future__ import annotations

from mission.rsn.dataset import DatasetError, ObjectRecord, parse_jsonl, record_from_dict
from mission.rsn.encoder import CharTrigramEncoder, TextEncoder
from mission.rsn.labels import EVAL_LABELS, normalize_label
from mission.rsn.mlp import MlpWeights, TrainParams, train_mlp
from mission.rsn.network import (
    RelationalSemanticNetwork,
    RoomPredictor,
    RsnInputError,
    RsnPrediction,
)
from mission.rsn.room_types import ROOM_TYPES

__all__ = [
    "EVAL_LABELS",
    "ROOM_TYPES",
    "CharTrigramEncoder",
    "DatasetError",
    "MlpWeights",
    "ObjectRecord",
    "RelationalSemanticNetwork",
    "RoomPredictor",
    "RsnInputError",
    "RsnPrediction",
    "TextEncoder",
    "TrainParams",
    "normalize_label",
    "parse_jsonl",
    "record_from_dict",
    "train_mlp",
]
