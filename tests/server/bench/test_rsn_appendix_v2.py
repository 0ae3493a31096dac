"""`seek rsn eval --appendix` (server.bench.rsn_v2.appendix_c_v2): each encoder's choices
are made on the validation that `seek rsn train` uses (category folds by default), and the
row says which."""

from __future__ import annotations

from mission.rsn.encoder import CharTrigramEncoder
from mission.rsn.training_v2 import GridV2
from server.bench.rsn_v2 import appendix_c_v2


def test_appendix_rows_are_chosen_on_the_category_folds() -> None:
    grid = GridV2(kinds=("mean", "knn"), ks=(1, 5))
    (row,) = appendix_c_v2({"trigrams": CharTrigramEncoder()}, grid)
    assert row["chosen_on"].startswith("validation by category: 5 folds")
    assert row["chosen"] in ("mean", "knn") and set(row["validation"]) == {"mean", "knn"}
    assert row["heldout_chosen"]["mse"] > 0 and row["heldout_knn"]["model"].endswith("-NN")
    assert "heldout_mlp" not in row  # no MLP candidate in this grid


def test_objects_validation_is_said_too() -> None:
    grid = GridV2(kinds=("mean", "knn"), ks=(5,), validation="objects")
    (row,) = appendix_c_v2({"trigrams": CharTrigramEncoder()}, grid)
    assert row["chosen_on"].startswith("validation split")
