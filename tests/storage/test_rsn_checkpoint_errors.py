"""A bad RSN checkpoint file is refused with an error that names the file and the problem."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from storage.rsn_store import (
    CHECKPOINT_FORMAT,
    CHECKPOINT_FORMAT_V2,
    RsnUnavailable,
    load_checkpoint,
    load_checkpoint_v2,
)


@pytest.mark.parametrize(
    ("load", "other_format"),
    [(load_checkpoint, CHECKPOINT_FORMAT_V2), (load_checkpoint_v2, CHECKPOINT_FORMAT)],
)
def test_missing_unreadable_and_foreign_checkpoints_are_refused(
    tmp_path: Path, load, other_format: str
) -> None:
    with pytest.raises(RsnUnavailable, match="no RSN checkpoint at .*missing.pt"):
        load(tmp_path / "missing.pt")
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a torch file")
    with pytest.raises(RsnUnavailable, match="cannot read RSN checkpoint .*junk.pt"):
        load(junk)
    foreign = tmp_path / "foreign.pt"
    torch.save({"format": other_format}, foreign)
    with pytest.raises(RsnUnavailable, match="foreign.pt is not a"):
        load(foreign)
