"""`seek rsn`: predict, train, eval, distill and bench the Relational Semantic Network."""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import typer
from rich.console import Console
from rich.table import Table

app = typer.Typer(
    help="Relational Semantic Network: where objects usually are (paper V.B, Appendix C).",
    no_args_is_help=True,
)
_out = Console(soft_wrap=True, width=None if sys.stdout.isatty() else 160)
_err = Console(stderr=True, soft_wrap=True)

PAPER_TABLE = (
    ("bge-small (paper)", "33 M", 0.051),
    ("CLIP text encoder (paper)", "65 M", 0.052),
    ("bge-base (paper)", "109 M", 0.045),
    ("bert-base-uncased (paper)", "110 M", 0.043),
)


def _fail(msg: str, code: int = 1) -> None:
    _err.print(f"[red]error:[/red] {msg}")
    raise typer.Exit(code)


def _load(checkpoint: Path | None, source: str) -> Any:
    if source == "llm":
        from mission.rsn.open_vocab import OpenVocabularyRsn
        from server.llm import ChatClient, LlmError, llm_config

        try:
            cfg = llm_config()
        except LlmError as exc:
            _fail(str(exc), 2)
        if cfg is None:
            _fail("--source llm needs an endpoint: set SEEK_LLM_URL and SEEK_LLM_MODEL", 2)
        assert cfg is not None
        return OpenVocabularyRsn(ChatClient(cfg))
    if source != "rsn":
        _fail(f"unknown --source {source!r}; choose rsn or llm", 2)
    from server.cli.ui import load_rsn
    from storage.rsn_store import RsnUnavailable

    try:
        return load_rsn(checkpoint)
    except RsnUnavailable as exc:
        _fail(str(exc), 2)


def _parse_query(line: str, where: str) -> tuple[str, list[str], str | None]:
    try:
        obj = json.loads(line)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{where}: not JSON ({exc})") from exc
    if not isinstance(obj, dict):
        raise ValueError(f"{where}: expected an object with 'object' and 'rooms'")
    name, rooms = obj.get("object"), obj.get("rooms")
    if not isinstance(name, str):
        raise ValueError(f"{where}: 'object' must be text")
    if not isinstance(rooms, list) or not all(isinstance(r, str) for r in rooms):
        raise ValueError(f"{where}: 'rooms' must be a list of room labels (text)")
    building = obj.get("building_type")
    if building is not None and (not isinstance(building, str) or not building.strip()):
        raise ValueError(f"{where}: 'building_type' must be non-empty text (or left out)")
    return name, rooms, building


def _with_building(d: dict[str, Any], building: str | None) -> dict[str, Any]:
    from mission.building_type import normalize_building_type

    d["building_type"] = normalize_building_type(building)
    return d


@app.command()
def predict(
    object_: str | None = typer.Option(None, "--object", help="Object name, e.g. 'coffee mug'."),
    rooms: str | None = typer.Option(
        None, "--rooms", help="Comma-separated room labels, e.g. 'kitchen,Corridor 2.01'."
    ),
    input_: Path | None = typer.Option(
        None,
        "--input",
        help='JSON lines of {"object": ..., "rooms": [...], "building_type"?: ...};'
        " one model load for all.",
    ),
    building_type: str | None = typer.Option(
        None,
        "--building-type",
        help="home, office, industrial, hospital, school, retail or free text (default: unknown).",
    ),
    output: Path | None = typer.Option(
        None, "--output", help="Where to write the JSON-lines answers (default: stdout)."
    ),
    json_out: bool = typer.Option(False, "--json", help="Print JSON instead of a table."),
    checkpoint: Path | None = typer.Option(
        None, "--checkpoint", help="RSN checkpoint (default: the shipped one)."
    ),
    source: str = typer.Option(
        "rsn", "--source", help="rsn (MLP, offline) or llm (open-vocabulary, needs SEEK_LLM_URL)."
    ),
) -> None:
    """P(room so labelled holds the object) per label, and P(seen on entering without search)."""
    from mission.rsn.network import RsnInputError

    if input_ is not None:
        if object_ is not None or rooms is not None:
            _fail("give either --input or --object/--rooms, not both", 2)
        if not input_.is_file():
            _fail(f"--input {input_}: no such file", 2)
        queries: list[tuple[str, list[str], str | None]] = []
        try:
            for n, line in enumerate(input_.read_text(encoding="utf-8").splitlines(), 1):
                if line.strip():
                    queries.append(_parse_query(line, f"{input_}:{n}"))
        except (ValueError, UnicodeDecodeError) as exc:
            _fail(str(exc), 2)
        model = _load(checkpoint, source)
        if hasattr(model, "warm"):
            model.warm([q[0] for q in queries])
        lines = []
        for n, (name, labels, building) in enumerate(queries, 1):
            try:
                pred = model.predict(name, labels, building or building_type)
                lines.append(json.dumps(_with_building(pred.to_dict(), building or building_type)))
            except RsnInputError as exc:
                _fail(f"query {n}: {exc}", 2)
        text = "".join(line + "\n" for line in lines)
        if output is None:
            sys.stdout.write(text)
        else:
            tmp = output.with_name(output.name + ".tmp")
            tmp.write_text(text, encoding="utf-8")
            os.replace(tmp, output)
            _err.print(f"{len(lines)} predictions written to {output}")
        return
    if object_ is None or rooms is None:
        _fail("give --object and --rooms (or --input FILE)", 2)
    assert object_ is not None and rooms is not None
    labels = [r.strip() for r in rooms.split(",") if r.strip()]
    if not labels:
        _fail("--rooms holds no room label", 2)
    model = _load(checkpoint, source)
    try:
        pred = model.predict(object_, labels, building_type)
    except RsnInputError as exc:
        _fail(str(exc), 2)
    if json_out:
        _out.print_json(json.dumps(_with_building(pred.to_dict(), building_type)))
        return
    table = Table(title=f"P({pred.object} in room)")
    table.add_column("room label")
    table.add_column("p", justify="right")
    table.add_column("room types")
    for lbl, p in pred.rooms.items():
        types = ", ".join(f"{t} {w:.2f}" for t, w in pred.room_types.get(lbl, {}).items())
        table.add_row(lbl, f"{p:.3f}", types)
    _out.print(table)
    _out.print(f"p_visible (seen on entry without a careful search): {pred.p_visible:.3f}")
    if pred.out_of_vocabulary:
        near = ", ".join(f"{n} ({s:.2f})" for n, s in pred.nearest)
        _out.print(f"[yellow]not in the training set[/yellow]; nearest training objects: {near}")


def _floats(text: str, what: str) -> tuple[float, ...]:
    try:
        vals = tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        _fail(f"{what}: expected comma-separated numbers, got {text!r}", 2)
    if not vals or any(v <= 0 for v in vals):
        _fail(f"{what}: expected positive numbers, got {text!r}", 2)
    return vals


@app.command()
def split(
    freeze: bool = typer.Option(
        False, "--freeze", help="Write mission/rsn/data/splits_v2.json (a new held-out release)."
    ),
) -> None:
    """The v2 held-out split: whole categories, minus near-duplicates of training objects."""
    from server.bench.rsn_v2 import freeze_split
    from storage.rsn_store import RsnUnavailable, splits_v2_path

    if not freeze:
        from storage.rsn_store import load_splits_v2

        try:
            doc = load_splits_v2()
        except RsnUnavailable as exc:
            _fail(str(exc), 2)
    else:
        with _err.status("freezing the v2 split") as status:
            doc = freeze_split(say=status.update)
        _err.print(f"wrote {splits_v2_path()}")
    _out.print(
        f"held-out categories {doc['heldout_categories']}: {len(doc['heldout'])} held-out "
        f"objects; {len(doc['moved_to_training'])} near-duplicates (cosine >= "
        f"{doc['near_duplicate_cosine']}) moved to training"
    )


@app.command()
def train(
    data: str = typer.Option(
        "v2", "--data", help="v2: objects/*.jsonl (building types, 51 room types); v1: train.jsonl."
    ),
    seed: int = typer.Option(0, "--seed", help="Random seed (same seed, same weights)."),
    epochs: int = typer.Option(
        2500, "--epochs", min=1, help="Most epochs tried; the number used is chosen on validation."
    ),
    epoch_step: int = typer.Option(
        100, "--epoch-step", min=1, help="Validation MSE is read every this many epochs."
    ),
    lrs: str = typer.Option(
        "1e-3,2e-3,4e-3", "--lrs", help="Learning rates tried (chosen on validation)."
    ),
    label_l2: str = typer.Option(
        "1e-4,1e-3,1e-2", "--label-l2", help="L2 weights of the label head tried (validation)."
    ),
    validation_fraction: float = typer.Option(
        0.2, "--validation-fraction", min=0.05, max=0.5, help="Share of training objects."
    ),
    split_seed: int = typer.Option(0, "--split-seed", help="Seed of the validation split."),
    out: Path | None = typer.Option(
        None, "--out", help="Checkpoint to write (default: the shipped mission/rsn/data one)."
    ),
    train_set: str = typer.Option("train", "--train", help="Training set: 'train' or a .jsonl."),
    validation: str = typer.Option(
        "categories",
        "--validation",
        help="v2: 'categories' (folds of whole categories, as the held-out set) or "
        "'objects' (one split by object, --validation-fraction).",
    ),
    folds: int = typer.Option(5, "--folds", min=2, help="v2 --validation categories: folds."),
    kinds: str = typer.Option(
        "mean,knn,shrink,mlp",
        "--kinds",
        help="v2: candidates chosen among on validation (mean, knn, shrink = k-NN shrunk "
        "toward the mean, mlp); e.g. the simpler ones when the MLP failed the held-out gate.",
    ),
) -> None:
    """Train the RSN with all-MiniLM-L6-v2; every choice on a validation split of training.

    The held-out set is not read: `seek rsn eval` scores it.
    """
    if data == "v2":
        _train_v2(
            seed,
            epochs,
            epoch_step,
            lrs,
            validation_fraction,
            split_seed,
            out,
            validation,
            folds,
            kinds,
        )
        return
    if data != "v1":
        _fail(f"--data {data!r}: choose v2 or v1", 2)
    from mission.rsn.dataset import DatasetError
    from mission.rsn.mlp import TrainParams
    from mission.rsn.training import ChoiceGrid, choose_and_fit
    from storage.rsn_store import (
        ENCODER_NAME,
        Checkpoint,
        RsnUnavailable,
        default_checkpoint,
        file_sha256,
        load_dataset,
        load_encoder,
        resolve_dataset,
        save_checkpoint,
    )

    grid = ChoiceGrid(
        learning_rates=_floats(lrs, "--lrs"),
        max_epochs=epochs,
        epoch_step=min(epoch_step, epochs),
        label_l2=_floats(label_l2, "--label-l2"),
        split_seed=split_seed,
        validation_fraction=validation_fraction,
    )
    try:
        tr = load_dataset(train_set)
    except (FileNotFoundError, DatasetError) as exc:
        _fail(str(exc), 2)
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        enc = load_encoder()
    except RsnUnavailable as exc:
        _fail(str(exc), 2)
    try:
        with _err.status(f"training on {len(tr)} objects (seed {seed})") as status:
            fitted, choices, split = choose_and_fit(
                enc, tr, grid, TrainParams(seed=seed), on_phase=status.update
            )
    except ValueError as exc:
        _fail(str(exc), 2)
    path = out or default_checkpoint()
    info = {
        "seed": seed,
        "epochs": choices.epochs,
        "lr": choices.lr,
        "train_objects": len(tr),
        "fit_objects": len(split.fit),
        "validation_objects": [r.name for r in split.validation],
        "train_sha256": file_sha256(resolve_dataset(train_set)),
        "validation_mse": choices.validation_mse,
        "mlp_params": fitted.mlp.n_params,
        "choices": choices.as_dict(),
        "train_seconds": round(time.perf_counter() - t0, 2),
        "train_cpu_seconds": round(time.process_time() - c0, 2),
    }
    save_checkpoint(
        path,
        Checkpoint(
            encoder=ENCODER_NAME,
            mlp=fitted.mlp,
            train_objects=fitted.train_objects,
            train_embeddings=fitted.train_embeddings,
            prototypes=fitted.prototypes,
            prototype_type=fitted.prototype_type,
            label_head=fitted.label_head,
            mapper=choices.mapper,
            info=info,
        ),
    )
    _out.print(
        f"wrote {path} ({path.stat().st_size // 1024} KiB); chosen on the {choices.chosen_on}: "
        f"learning rate {choices.lr:g}, {choices.epochs} epochs (validation MSE "
        f"{choices.validation_mse:.4f}), label mapper '{choices.mapper}'"
        f"{f' (L2 {choices.label_l2:g})' if choices.mapper == 'learned' else ''}; "
        f"refit on all {len(tr)} training objects; {fitted.mlp.n_params} MLP parameters, "
        f"{info['train_seconds']} s wall, {info['train_cpu_seconds']} s CPU"
    )


def _train_v2(
    seed: int,
    epochs: int,
    epoch_step: int,
    lrs: str,
    validation_fraction: float,
    split_seed: int,
    out: Path | None,
    validation: str = "categories",
    folds: int = 5,
    kinds: str = "mean,knn,shrink,mlp",
) -> None:
    from mission.rsn.dataset import DatasetError
    from mission.rsn.training_v2 import GridV2
    from server.bench.rsn_v2 import train_v2
    from storage.rsn_store import RsnUnavailable

    rates = _floats(lrs, "--lrs")
    chosen = tuple(dict.fromkeys(k.strip() for k in kinds.split(",") if k.strip()))
    if not chosen or not set(chosen) <= {"mean", "knn", "shrink", "mlp"}:
        _fail(f"--kinds {kinds!r}: comma-separated among mean, knn, shrink, mlp", 2)
    grid = GridV2(
        kinds=chosen,  # type: ignore[arg-type]
        max_epochs=min(epochs, 2500),
        epoch_step=min(epoch_step, epochs),
        lr=rates[0],
        lrs=tuple(rates),
        split_seed=split_seed,
        validation_fraction=validation_fraction,
        validation=validation,  # type: ignore[arg-type]
        folds=folds,
    )
    if validation not in ("categories", "objects"):
        _fail(f"--validation {validation!r}: choose categories or objects", 2)
    try:
        with _err.status("training the RSN v2") as status:
            path, fitted, info = train_v2(out, seed, grid, say=status.update)
    except (FileNotFoundError, DatasetError, RsnUnavailable, ValueError) as exc:
        _fail(str(exc), 2)
    c = fitted.choices
    scores = ", ".join(f"{k} {v:.5f}" for k, v in c.scores.items() if " " not in k)
    _out.print(
        f"wrote {path} ({path.stat().st_size // 1024} KiB); chosen on the {c.chosen_on}: "
        f"'{c.kind}' ships (validation MSE {scores}); k={c.k}, "
        + (f"MLP learning rate {c.lr:g} and {c.epochs} epochs, " if "mlp" in c.scores else "")
        + (
            f"shrunk k-NN k={c.shrink['k']} weight {c.shrink['weight']:g} floor "
            f"{c.shrink['floor']} in {c.shrink['space']} space, "
            if c.shrink
            else ""
        )
        + f"temperature {c.temperature:.3f} (temperature scaling of the presence logits); "
        f"{info['train_seconds']} s wall, {info['train_cpu_seconds']} s CPU"
    )


@app.command("eval")
def eval_(
    data: str = typer.Option("v2", "--data", help="v2 (objects/*.jsonl) or v1 (heldout.jsonl)."),
    checkpoint: Path | None = typer.Option(
        None, "--checkpoint", help="RSN checkpoint (default: the shipped one)."
    ),
    seed: int = typer.Option(0, "--seed", help="Seed for encoders trained here."),
    json_out: bool = typer.Option(False, "--json", help="Print JSON instead of tables."),
    encoders: list[str] = typer.Option(
        [],
        "--encoder",
        help="v2 Appendix C: NAME=DIR of a local sentence-transformers folder (repeatable);"
        " all-MiniLM-L6-v2 and char trigrams are always in.",
    ),
    appendix: bool = typer.Option(
        False, "--appendix", help="v2: also the Appendix C table per encoder (trains each)."
    ),
    procthor_dir: Path | None = typer.Option(
        None, "--procthor-dir", help="ProcTHOR houses to check against (default: shared/data)."
    ),
) -> None:
    """Held-out scores (frozen split), room-label accuracy and checks against AI2-THOR."""
    if data == "v2":
        _eval_v2(checkpoint, seed, json_out, encoders, appendix, procthor_dir)
        return
    if data != "v1":
        _fail(f"--data {data!r}: choose v2 or v1", 2)
    from server.bench.rsn_eval import appendix_c
    from storage.rsn_store import RsnUnavailable

    try:
        with _err.status("evaluating the RSN") as status:
            res = appendix_c(checkpoint, seed, on_phase=status.update)
    except RsnUnavailable as exc:
        _fail(str(exc), 2)
    rows, mapping = res["rows"], res["label_mapping"]
    ho = range(res["heldout_objects"])
    if json_out:
        _out.print_json(
            json.dumps(
                {
                    "heldout_objects": res["heldout_objects"],
                    "train_objects": res["train_objects"],
                    "rows": [r.as_dict() for r in rows],
                    "paper": [{"model": m, "params": p, "mse": e} for m, p, e in PAPER_TABLE],
                    "label_mapping": [m.as_dict() for m in mapping],
                    "mapper_in_use": res["mapper_in_use"],
                    "knn_k": res["knn_k"],
                    "test_labels": res["test_labels"],
                }
            )
        )
        return
    t = Table(title=f"RSN prediction error on {len(ho)} held-out objects (Appendix C)")
    for c in (
        "model",
        "encoder params",
        "MLP params",
        "MSE (28 outputs)",
        "MSE rooms",
        "MSE p_visible",
    ):
        t.add_column(c, justify="right" if c != "model" else "left")
    for r in rows:
        t.add_row(
            r.model,
            f"{r.encoder_params / 1e6:.1f} M" if r.encoder_params else "0",
            f"{r.mlp_params / 1e3:.0f} k" if r.mlp_params else "0",
            f"{r.mse:.4f}",
            f"{r.mse_rooms:.4f}",
            f"{r.mse_visible:.4f}",
        )
    for m, p, e in PAPER_TABLE:
        t.add_row(m, p, "", f"{e:.3f}", "", "")
    _out.print(t)
    lt = Table(
        title=f"Room-label mapping on {res['test_labels']} test labels x held-out objects"
        " (mapper chosen on the validation labels)"
    )
    for c in ("mapper", "top-1 accuracy", "MSE mapping only", "MSE end to end", "in use"):
        lt.add_column(c)
    for m in mapping:
        lt.add_row(
            m.mapper,
            f"{m.top1_accuracy:.3f}",
            f"{m.mse_mapping_only:.4f}",
            f"{m.mse_end_to_end:.4f}",
            "yes" if m.mapper == res["mapper_in_use"] else "",
        )
    _out.print(lt)


def _default_procthor_dir() -> Path:
    from server.bench.paper import default_procthor_dir

    return default_procthor_dir()


def _eval_v2(
    checkpoint: Path | None,
    seed: int,
    json_out: bool,
    encoders: list[str],
    appendix: bool,
    procthor_dir: Path | None,
) -> None:
    from server.bench.rsn_checks import run_checks
    from server.bench.rsn_v2 import appendix_c_v2, heldout_table
    from storage.rsn_labels import room_label_table
    from storage.rsn_store import (
        RsnUnavailable,
        SentenceTransformerEncoder,
        default_checkpoint_v2,
        load_encoder,
        load_rsn,
    )

    extra: dict[str, Any] = {}
    for spec in encoders:
        name, sep, folder = spec.partition("=")
        if not sep or not Path(folder).is_dir():
            _fail(f"--encoder {spec!r}: expected NAME=DIR of a local model folder", 2)
        extra[name] = folder
    try:
        with _err.status("evaluating the RSN v2") as status:
            res: dict[str, Any] = {"heldout": heldout_table(checkpoint, say=status.update)}
            rsn = load_rsn(checkpoint or default_checkpoint_v2())
            status.update("room labels: mapper chosen on validation, scored on test")
            res["room_labels"] = room_label_table(load_encoder()).rows()
            status.update("checking against AI2-THOR / ProcTHOR (checking only)")
            res["checks"] = run_checks(rsn, procthor_dir or _default_procthor_dir())
            if appendix:
                from mission.rsn.encoder import CharTrigramEncoder
                from mission.rsn.training_v2 import GridV2

                encs: dict[str, Any] = {"all-MiniLM-L6-v2": load_encoder()}
                for name, folder in extra.items():
                    encs[name] = SentenceTransformerEncoder(folder, name)
                encs["char trigrams (no pretrained knowledge)"] = CharTrigramEncoder()
                res["appendix_c"] = appendix_c_v2(
                    encs, GridV2(max_epochs=400, epoch_step=100), seed, say=status.update
                )
    except RsnUnavailable as exc:
        _fail(str(exc), 2)
    if "unavailable" in res["checks"]:
        # issue 13 point 5: skip with a clear message offline only outside CI
        why = res["checks"]["unavailable"]
        if os.environ.get("CI") == "true":
            _fail(f"CI=true: the AI2-THOR annotation checks must run, but {why}", 1)
        _err.print(
            "[yellow]AI2-THOR annotations and iTHOR rooms not checked (skipped: outside CI; "
            f"with CI=true this is an error):[/yellow] {why}"
        )
    if json_out:
        _out.print_json(json.dumps(res, default=float))
        return
    h = res["heldout"]
    t = Table(
        title=f"RSN v2 on {h['heldout_objects']} frozen held-out objects (new categories);"
        f" '{h['kind']}' ships (chosen on validation)"
    )
    for c in ("model", "MSE (all outputs)", "MSE presence", "MSE p_visible", "Brier (expected)"):
        t.add_column(c, justify="left" if c == "model" else "right")
    for r in h["rows"]:
        t.add_row(
            r["model"],
            f"{r['mse']:.5f}",
            f"{r['mse_presence']:.5f}",
            f"{r['mse_visible']:.4f}",
            f"{r['brier']:.5f}",
        )
    _out.print(t)
    lt = Table(title="Room labels -> extended room types (chosen on validation, test once)")
    for c in ("split", "mapper", "labels", "top-1", "top-3"):
        lt.add_column(c)
    for r in res["room_labels"]:
        lt.add_row(r["split"], r["mapper"], str(r["n"]), f"{r['top1']:.3f}", f"{r['top3']:.3f}")
    _out.print(lt)
    ct = Table(title="Checked against data nobody here wrote (home, never used for training)")
    for c in ("reference", "AUC", "rank correlation", "Brier", "Brier of a constant", "pairs"):
        ct.add_column(c)
    chk = res["checks"]
    for key, title, rho in (
        ("placement_annotations", "AI2-THOR placement annotations (0/1/2)", "spearman"),
        ("ithor_rooms", "iTHOR 120 rooms: objects present", "spearman_share"),
        ("procthor_houses", "20 ProcTHOR houses: objects present", "spearman_share"),
    ):
        if key in chk:
            r = chk[key]
            ct.add_row(
                title,
                f"{r['auc']:.3f}",
                f"{r[rho]:.3f}",
                f"{r['brier']:.4f}" if "brier" in r else "",
                f"{r['brier_constant']:.4f}" if "brier_constant" in r else "",
                str(r["pairs"]),
            )
    _out.print(ct)
    wo = chk.get("placement_annotations", {}).get("within_object")
    if wo:
        _out.print(
            "AI2-THOR placement annotations, diagnostic (not the goal; the goal is the pooled "
            f"AUC above): within-object AUC {wo['auc_within_object']:.3f} (mean over the "
            f"{wo['objects_with_both_classes']} object types with both classes), AUC of p / "
            f"the object's largest p {wo['auc_normalised']:.3f}"
        )
    for row in res.get("appendix_c", []):
        _out.print(
            f"Appendix C, {row['encoder']} ({row['encoder_params'] / 1e6:.1f} M): chosen "
            f"{row['chosen']}; held-out MSE {row['heldout_chosen']['mse']:.5f}, k-NN "
            f"{row['heldout_knn']['mse']:.5f}"
            + (f", MLP {row['heldout_mlp']['mse']:.5f}" if "heldout_mlp" in row else "")
        )


@app.command()
def distill(
    objects: str | None = typer.Option(None, "--objects", help="Comma-separated object names."),
    objects_file: Path | None = typer.Option(
        None, "--objects-file", help="File with one object name per line."
    ),
    out: Path = typer.Option(..., "--out", help="JSON-lines data set to write or extend."),
    batch_size: int = typer.Option(5, "--batch-size", min=1, max=50, help="Objects per query."),
    retries: int = typer.Option(2, "--retries", min=0, max=10, help="Retries per bad answer."),
) -> None:
    """Ask an OpenAI-compatible endpoint (SEEK_LLM_URL/MODEL/API_KEY) for new data, in batches."""
    from mission.rsn.dataset import DatasetError, normalize_object, parse_jsonl, to_jsonl
    from mission.rsn.distill import distill_messages, parse_distill_answer
    from server.llm import ChatClient, LlmError, llm_config

    names: list[str] = []
    if objects:
        names += [o.strip() for o in objects.split(",") if o.strip()]
    if objects_file is not None:
        if not objects_file.is_file():
            _fail(f"--objects-file {objects_file}: no such file", 2)
        names += [ln.strip() for ln in objects_file.read_text().splitlines() if ln.strip()]
    if not names:
        _fail("no objects: give --objects or --objects-file", 2)
    bad_names = [n for n in names if len(n) > 200]
    if bad_names:
        _fail(f"object names over 200 characters: {bad_names[:3]}", 2)
    try:
        cfg = llm_config()
    except LlmError as exc:
        _fail(str(exc), 2)
    if cfg is None:
        _fail("no endpoint: set SEEK_LLM_URL and SEEK_LLM_MODEL (and SEEK_LLM_API_KEY)", 2)
    assert cfg is not None
    existing = []
    if out.is_file():
        try:
            existing = parse_jsonl(out.read_text(encoding="utf-8"), str(out))
        except DatasetError as exc:
            _fail(f"{out} exists and is not a valid data set: {exc}", 2)
    have = {normalize_object(r.name) for r in existing}
    todo = list(dict.fromkeys(n for n in names if normalize_object(n) not in have))
    new, failed = [], []
    from rich.progress import Progress

    with ChatClient(cfg) as chat, Progress(console=_err, transient=True) as prog:
        task = prog.add_task("distilling", total=len(todo))
        for i in range(0, len(todo), batch_size):
            batch = todo[i : i + batch_size]
            messages = distill_messages(batch)
            recs = None
            for attempt in range(retries + 1):
                try:
                    answer = chat(messages)
                except LlmError as exc:
                    _err.print(f"batch {batch}: endpoint error ({exc})")
                    break
                try:
                    recs = parse_distill_answer(answer, batch)
                    break
                except DatasetError as exc:
                    _err.print(f"batch {batch}: bad answer ({exc}), attempt {attempt + 1}")
                    messages = [
                        *distill_messages(batch),
                        {"role": "assistant", "content": answer},
                        {"role": "user", "content": f"Invalid answer: {exc}. Answer again."},
                    ]
            if recs is None:
                failed += batch
            else:
                new += recs
            prog.advance(task, len(batch))
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(to_jsonl([*existing, *new]), encoding="utf-8")
    os.replace(tmp, out)
    _out.print(
        f"{len(new)} new objects written to {out} ({len(existing)} kept, "
        f"{len(names) - len(todo)} already present)"
    )
    if failed:
        _err.print(f"[red]no valid answer for[/red] {failed}")
        raise typer.Exit(1)


def fresh_batch(n: int) -> list[str]:
    """`n` distinct object names no bench step asked before (nor training names)."""
    colours = ("grey", "green", "yellow", "white", "black", "orange", "purple", "brown")
    things = ("hose", "clamp", "switch", "cover", "bracket", "drum", "filter", "gauge", "box")
    return [f"{colours[k % 8]} {things[(k // 8) % 9]} no {k}" for k in range(n)]


def _rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


@app.command()
def bench(
    site: str = typer.Option("demo", "--site", help="Site whose room labels are queried."),
    n: int = typer.Option(200, "--n", min=10, help="Timed predictions of new objects."),
    json_out: bool = typer.Option(False, "--json", help="Print JSON."),
    checkpoint: Path | None = typer.Option(
        None, "--checkpoint", help="RSN checkpoint (default: the shipped one)."
    ),
) -> None:
    """Model load time, resident memory, warm latency for a new object, and one batch of
    1,000 new objects x 40 new room labels."""
    import numpy as np

    from storage.files import load_site_named

    labels = [r.label for r in load_site_named(site).rooms]
    rss0 = _rss_mb()
    t0, c0 = time.perf_counter(), time.process_time()
    from storage.rsn_store import load_rsn

    rsn = load_rsn(checkpoint)
    load_s = time.perf_counter() - t0
    load_cpu_s = time.process_time() - c0
    rss1 = _rss_mb()
    for w in ("warm-up object", "another warm-up", "third one"):
        rsn.predict(w, labels)
    # New objects: never asked before in this process (and not training names).
    adjectives = ("red", "spare", "broken", "portable", "old", "small", "metal", "blue")
    nouns = ("valve", "sensor", "cable", "tablet", "crate", "panel", "bottle", "tool", "sign")
    fresh = [f"{a} {b} #{k}" for k in range(n) for a, b in [(adjectives[k % 8], nouns[k % 9])]]
    # Wall time, and the thread's CPU time (what the wall time is on an idle core: the
    # encoder runs on one thread).
    lat, cpu = [], []
    for obj in fresh[:n]:
        t, c = time.perf_counter(), time.thread_time()
        rsn.predict(obj, labels)
        lat.append((time.perf_counter() - t) * 1000.0)
        cpu.append((time.thread_time() - c) * 1000.0)
    lat_new_labels = []
    for k, obj in enumerate(fresh[: min(n, 50)]):
        rsn.clear_label_cache()  # a site never seen before
        t = time.perf_counter()
        rsn.predict(obj + " x", [f"{lbl} {k}x" for lbl in labels])
        lat_new_labels.append((time.perf_counter() - t) * 1000.0)
    a, b = np.asarray(lat), np.asarray(lat_new_labels)
    # One batch: 1,000 objects never asked before x 40 room labels never seen before.
    batch_labels = [f"{lbl} B{k}" for k, lbl in enumerate((labels * 2)[:40])]
    batch_objects = [f"{obj} batch" for obj in fresh_batch(1000)]
    rsn.clear_label_cache()
    tb, cb = time.perf_counter(), time.process_time()
    if hasattr(rsn, "predict_matrix"):
        mat, _vis = rsn.predict_matrix(batch_objects, batch_labels)
        batch_shape = list(mat.shape)
    else:
        rsn.warm(batch_objects)
        batch_shape = [len([rsn.predict(o, batch_labels) for o in batch_objects]), 40]
    batch_s, batch_cpu_s = time.perf_counter() - tb, time.process_time() - cb
    res = {
        "site": site,
        "rooms": len(labels),
        "load_s": round(load_s, 3),
        "load_cpu_s": round(load_cpu_s, 3),
        "load_average_1min": round(os.getloadavg()[0], 2),
        "rss_mb_before_load": round(rss0, 1),
        "rss_mb_after_load": round(rss1, 1),
        "rss_mb_after_bench": round(_rss_mb(), 1),
        "predict_ms_new_object": {
            "p50": round(float(np.percentile(a, 50)), 2),
            "p95": round(float(np.percentile(a, 95)), 2),
            "max": round(float(a.max()), 2),
        },
        "predict_cpu_ms_new_object": {
            "p50": round(float(np.percentile(cpu, 50)), 2),
            "p95": round(float(np.percentile(cpu, 95)), 2),
        },
        "predict_ms_new_object_new_site": {
            "p50": round(float(np.percentile(b, 50)), 2),
            "p95": round(float(np.percentile(b, 95)), 2),
            "max": round(float(b.max()), 2),
        },
        "batch_1000x40": {
            "shape": batch_shape,
            "seconds": round(batch_s, 2),
            "cpu_seconds": round(batch_cpu_s, 2),
        },
        "model": type(rsn).__name__,
        "targets": {"predict_ms": 10, "load_s": 5, "rss_mb": 500, "batch_1000x40_s": 10},
    }
    if json_out:
        _out.print_json(json.dumps(res))
        return
    _out.print(
        f"load {res['load_s']} s ({res['load_cpu_s']} s CPU); resident memory "
        f"{res['rss_mb_after_bench']} MB; load average {res['load_average_1min']}"
    )
    _out.print(f"new object, {len(labels)} rooms, CPU time: {res['predict_cpu_ms_new_object']} ms")
    _out.print(f"new object, {len(labels)} rooms: {res['predict_ms_new_object']} ms")
    _out.print(f"new object and new labels: {res['predict_ms_new_object_new_site']} ms")
    _out.print(
        f"one batch of 1,000 new objects x 40 new room labels: {res['batch_1000x40']['seconds']}"
        f" s ({res['batch_1000x40']['cpu_seconds']} s CPU)"
    )
