"""Target resolver: what the operator typed -> the class to search for.

One resolver serves the CLI, the server, the console (through the server), the simulator
and the benchmarks. `TargetResolver.resolve("AED")` answers a `TargetResolution`:

- `cls`: the canonical class ("defibrillator"), what the operator is shown;
- `prior_class`: the name the room prior (RSN) is asked about ("AED defibrillator", the
  RSN's own name for that class; the class name itself when the RSN has no such object);
- `matches`: the detector labels that count as the target (the site's labels that resolve
  to the same class: "defibrillator"), so a detection is judged by class, not by string;
- `confidence` in [0, 1], `method` (exact, alias, typo, partial, embedding, unknown) and
  the runner-up `candidates`; `ambiguous` when two classes score within `margin`.

Vocabulary: the RSN's objects, a small curated alias table (`ALIAS_GROUPS` in
`storage.vocabulary_store`, with its source) and, per site, the detector's class list
(`with_detector`): a detector label joins the class it resolves to, or becomes a class of
its own. Scores of a typed text against a class are the best over the class's forms of:

- 1.0 for the same canonical words (case, punctuation, articles, plurals, word order);
- 0.97 for the same words once likely typos are corrected against the vocabulary's words;
- `partial_base + partial_gain * covered`: every typed word equals, or (when it is no word
  of the vocabulary) abbreviates, a distinct word of the form, in order ("defib" ->
  "defibrillator", "extinguisher" -> "fire extinguisher"); `covered` = typed / form words;
- the cosine similarity of the text embeddings (all-MiniLM-L6-v2, injected as `embed`).

A text is resolved when its best score reaches `threshold`, and ambiguous when a second
class is within `margin` of it; both were chosen on the shipped validation list
(`storage.vocabulary_store` / `seek bench resolve`), never on the test list or a demo site.
Everything here is pure: embeddings come in through `embed`.
"""

from __future__ import annotations

import difflib
import re
import unicodedata
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np

Embed = Callable[[Sequence[str]], np.ndarray]
"""Texts -> (n, dim) L2-normalised embeddings (e.g. `RelationalSemanticNetwork.embed`)."""

Method = Literal["exact", "alias", "typo", "partial", "embedding", "chosen", "unknown"]
FormSource = Literal["class", "rsn", "alias", "detector"]

ARTICLES = frozenset({"a", "an", "the", "some", "any", "one"})
_PUNCT = re.compile(r"[^\w\s]")


def _singular(word: str) -> str:
    """A plural English noun's singular by the common rules; other words unchanged."""
    if len(word) <= 3 or not word.isalpha():
        return word
    if word.endswith("ies") and len(word) > 4:
        return word[:-3] + "y"
    if word.endswith(("ches", "shes", "sses", "xes", "zes")):
        return word[:-2]
    if word.endswith("s") and not word.endswith(("ss", "us", "is")):
        return word[:-1]
    return word


def canonical_words(text: str) -> tuple[str, ...]:
    """Lower-case words without punctuation or articles, each in its singular form."""
    t = unicodedata.normalize("NFKC", text).lower().replace("'s ", " ")
    t = t.replace("_", " ").replace("-", " ").replace("/", " ")
    t = _PUNCT.sub(" ", t)
    return tuple(_singular(w) for w in t.split() if w not in ARTICLES)


def canonical(text: str) -> str:
    """The key two texts share when they name the same thing in the same words."""
    return " ".join(canonical_words(text))


def normalize_label(label: str) -> str:
    """Case, spacing and underscores do not change which class a label names.

    (The display form the planners and storage key on; `canonical` also drops articles
    and plurals.)"""
    return " ".join(label.replace("_", " ").replace("-", " ").lower().split())


@dataclass(frozen=True)
class ResolverParams:
    """Decision parameters (chosen on the validation list; see the module docstring).

    `threshold` and `margin` are what `fit_params` chose on the shipped validation list
    over the development vocabulary (`seek bench resolve --fit` checks they still are).

    threshold: the best score needed to resolve a text to a class.
    margin: a second class within this of the best makes the text ambiguous.
    typo_cutoff: difflib ratio for a word to count as a typo of a vocabulary word.
    partial_base, partial_gain: the partial-match score's base and its gain per covered
        fraction of the form's words (fixed by design, not tuned).
    min_abbrev: shortest typed word taken as an abbreviation of a longer one.
    min_typo: shortest typed word corrected as a typo (short words are too often real
        words close to a vocabulary word: "house" is not a typo of "hose").
    attach_threshold: a detector label joins a class only at this score or above (a
        label that merely resembles a class, "desk lamp" and "floor lamp", stays apart).
    """

    threshold: float = 0.66
    margin: float = 0.01
    typo_cutoff: float = 0.8
    partial_base: float = 0.75
    partial_gain: float = 0.2
    min_abbrev: int = 4
    min_typo: int = 6
    attach_threshold: float = 0.8


@dataclass(frozen=True)
class Form:
    """One way of writing a class, and where it comes from."""

    text: str
    source: FormSource
    key: str
    sorted_key: str


def _form(text: str, source: FormSource) -> Form:
    words = canonical_words(text)
    return Form(text, source, " ".join(words), " ".join(sorted(words)))


@dataclass(frozen=True)
class TargetClass:
    """A class: its name, the RSN's name for it, its forms and the detector's labels."""

    name: str
    prior_class: str
    forms: tuple[Form, ...]
    detector_labels: tuple[str, ...] = ()


@dataclass(frozen=True)
class Candidate:
    """A class a text may mean, with its score and how the score was reached."""

    cls: str
    score: float
    method: Method
    form: str

    def to_dict(self) -> dict[str, Any]:
        return {
            "class": self.cls,
            "score": round(self.score, 4),
            "method": self.method,
            "form": self.form,
        }


@dataclass(frozen=True)
class TargetResolution:
    """What a typed target resolved to (see the module docstring)."""

    query: str
    cls: str
    prior_class: str
    matches: tuple[str, ...]
    confidence: float
    method: Method
    known: bool
    ambiguous: bool = False
    candidates: tuple[Candidate, ...] = ()

    @property
    def known_class(self) -> bool:
        """The text named a class of the vocabulary (it may still be absent from the site)."""
        return self.method != "unknown"

    def is_match(self, label: str) -> bool:
        """Whether a detector label counts as the target (by class, not by string)."""
        return canonical(label) in self.match_keys

    @property
    def match_keys(self) -> frozenset[str]:
        return frozenset(canonical(m) for m in self.matches)

    def describe(self) -> str:
        """One line for people: "defibrillator (from 'AED', 0.93)"."""
        if not self.known:
            return (
                f"{self.cls} (from {self.query!r}, {self.confidence:.2f}; "
                "unknown to this site's detector)"
            )
        return f"{self.cls} (from {self.query!r}, {self.confidence:.2f})"

    def to_dict(self) -> dict[str, Any]:
        """The `target_resolved` object of the API and of `--json` outputs."""
        return {
            "query": self.query,
            "class": self.cls,
            "prior_class": self.prior_class,
            "matches": list(self.matches),
            "confidence": round(self.confidence, 4),
            "method": self.method,
            "known": self.known,
            "ambiguous": self.ambiguous,
            "candidates": [c.to_dict() for c in self.candidates],
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TargetResolution:
        """The inverse of `to_dict` (a stored mission's resolution)."""
        return cls(
            query=str(d["query"]),
            cls=str(d["class"]),
            prior_class=str(d.get("prior_class") or d["class"]),
            matches=tuple(str(m) for m in d.get("matches") or (d["class"],)),
            confidence=float(d.get("confidence", 1.0)),
            method=d.get("method", "exact"),
            known=bool(d.get("known", True)),
            ambiguous=bool(d.get("ambiguous", False)),
            candidates=tuple(
                Candidate(str(c["class"]), float(c["score"]), c["method"], str(c.get("form", "")))
                for c in d.get("candidates") or ()
            ),
        )

    @classmethod
    def literal(cls, target: str) -> TargetResolution:
        """No resolver: the target is its own class and only its own label matches."""
        name = normalize_label(target)
        return cls(target, name, name, (name,), 1.0, "exact", True)


class AmbiguousTarget(ValueError):
    """Two or more classes fit the text about equally; `candidates` lists them."""

    def __init__(self, resolution: TargetResolution) -> None:
        self.resolution = resolution
        names = ", ".join(f"{c.cls!r} ({c.score:.2f})" for c in self.candidates)
        super().__init__(f"target {resolution.query!r} is ambiguous: it may mean {names}")

    @property
    def candidates(self) -> tuple[Candidate, ...]:
        return self.resolution.candidates


class UnknownClass(ValueError):
    """A chosen class that is no class of the vocabulary."""


@dataclass(frozen=True)
class AliasGroup:
    """A curated group of names for one class (the first is the class name)."""

    names: tuple[str, ...]
    source: str = ""


@dataclass
class TargetResolver:
    """Resolves typed targets over a vocabulary of classes (build with `build`)."""

    classes: tuple[TargetClass, ...]
    embed: Embed
    params: ResolverParams = field(default_factory=ResolverParams)
    _vecs: dict[str, np.ndarray] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        self._index()

    def _index(self) -> None:
        self._by_key: dict[str, list[tuple[int, Form]]] = {}
        self._words: set[str] = set()
        for i, c in enumerate(self.classes):
            for f in c.forms:
                for k in {f.key, f.sorted_key}:
                    self._by_key.setdefault(k, []).append((i, f))
                self._words.update(f.key.split())
        self._form_rows = [(i, f) for i, c in enumerate(self.classes) for f in c.forms]
        # forms by word: a partial match needs a typed word equal to, or a prefix of, one
        self._rows_by_word: dict[str, list[int]] = {}
        for row, (_, f) in enumerate(self._form_rows):
            for w in set(f.key.split()):
                self._rows_by_word.setdefault(w, []).append(row)
        self._cache: dict[tuple[str, str | None], TargetResolution] = {}
        self._owner = np.asarray([i for i, _ in self._form_rows], dtype=np.int64)
        self._class_index = {c.name: i for i, c in enumerate(self.classes)}
        self._matrix: np.ndarray | None = None  # built on the first text that needs it
        self.encoded_forms = 0

    def _form_matrix(self) -> np.ndarray:
        """The forms' embeddings, one row per form (forms not yet embedded are, now)."""
        if self._matrix is None:
            todo = [f.key for _, f in self._form_rows if f.key not in self._vecs]
            todo = list(dict.fromkeys(k for k in todo if k))
            self.encoded_forms = len(todo)
            for start in range(0, len(todo), 256):
                chunk = todo[start : start + 256]
                for k, v in zip(chunk, self.embed(chunk), strict=True):
                    self._vecs[k] = np.asarray(v, dtype=np.float32)
            keys = [f.key for _, f in self._form_rows]
            dim = next(iter(self._vecs.values())).shape[0] if self._vecs else 1
            self._matrix = (
                np.stack([self._vecs.get(k, np.zeros(dim, np.float32)) for k in keys])
                if keys
                else np.zeros((0, dim), np.float32)
            )
        return self._matrix

    # ---- building ---------------------------------------------------------------------
    @classmethod
    def build(
        cls,
        rsn_objects: Iterable[str],
        aliases: Iterable[AliasGroup],
        embed: Embed,
        params: ResolverParams | None = None,
        known_vectors: dict[str, np.ndarray] | None = None,
    ) -> TargetResolver:
        """Classes from the RSN's objects and the alias groups (`known_vectors`: form key ->
        embedding already computed by the same encoder, e.g. shipped with the product).

        An alias group naming an RSN object becomes that object's class (its first name is
        the class name, the RSN's name stays the prior's); two groups sharing a name merge.
        """
        rsn = list(dict.fromkeys(o for o in rsn_objects if canonical(o)))
        rsn_by_key = {canonical(o): o for o in rsn}
        groups: list[list[str]] = []
        key_group: dict[str, int] = {}
        for g in aliases:
            names = [n for n in g.names if canonical(n)]
            if not names:
                continue
            hit = next((key_group[canonical(n)] for n in names if canonical(n) in key_group), None)
            if hit is None:
                hit = len(groups)
                groups.append([])
            for n in names:
                if canonical(n) not in key_group:
                    groups[hit].append(n)
                    key_group[canonical(n)] = hit
        classes: list[TargetClass] = []
        used_rsn: set[str] = set()
        for names in groups:
            prior = next(
                (rsn_by_key[canonical(n)] for n in names if canonical(n) in rsn_by_key), None
            )
            forms = [_form(names[0], "class")]
            for n in names[1:]:
                src: FormSource = "rsn" if canonical(n) in rsn_by_key else "alias"
                forms.append(_form(n, src))
            if prior is not None:
                used_rsn.add(canonical(prior))
            classes.append(
                TargetClass(
                    normalize_label(names[0]), prior or normalize_label(names[0]), tuple(forms)
                )
            )
        for o in rsn:
            if canonical(o) not in used_rsn:
                classes.append(TargetClass(normalize_label(o), o, (_form(o, "class"),)))
        return cls(tuple(classes), embed, params or ResolverParams(), dict(known_vectors or {}))

    def with_detector(self, labels: Iterable[str]) -> TargetResolver:
        """This vocabulary plus a detector's class list (e.g. a site's object labels).

        Each label joins the class it resolves to (unambiguously, above the threshold),
        else it becomes a class of its own. The embeddings already computed are reused.
        """
        classes = list(self.classes)
        extra: list[TargetClass] = []
        for label in dict.fromkeys(lbl for lbl in labels if canonical(lbl)):
            r = self.resolve(label)
            # a generic label is not a specific class ("chair" is no "office chair")
            if (
                r.known_class
                and not r.ambiguous
                and r.method != "partial"
                and r.confidence >= max(self.params.attach_threshold, self.params.threshold)
            ):
                i = self._class_index[r.cls]
                c = classes[i]
                if label not in c.detector_labels:
                    forms = c.forms
                    if all(f.key != canonical(label) for f in forms):
                        forms = (*forms, _form(label, "detector"))
                    classes[i] = replace(
                        c, forms=forms, detector_labels=(*c.detector_labels, label)
                    )
                continue
            hit = next((k for k, c in enumerate(extra) if c.forms[0].key == canonical(label)), None)
            if hit is None:
                name = normalize_label(label)
                extra.append(TargetClass(name, name, (_form(label, "detector"),), (label,)))
            else:
                e = extra[hit]
                extra[hit] = replace(e, detector_labels=(*e.detector_labels, label))
        out = TargetResolver(tuple(classes + extra), self.embed, self.params, self._vecs)
        return out

    # ---- resolving --------------------------------------------------------------------
    def class_names(self) -> list[str]:
        return [c.name for c in self.classes]

    def detector_labels(self) -> list[str]:
        return [lbl for c in self.classes for lbl in c.detector_labels]

    def _correct(self, words: Sequence[str]) -> tuple[str, ...]:
        out = []
        for w in words:
            if w in self._words or len(w) < self.params.min_typo or not w.isalpha():
                out.append(w)
                continue
            # a typo adds, drops, swaps or changes a letter: lengths differ by one at most
            near = [v for v in self._words if abs(len(v) - len(w)) <= 1]
            m = difflib.get_close_matches(w, near, n=1, cutoff=self.params.typo_cutoff)
            out.append(m[0] if m else w)
        return tuple(out)

    def _partial(self, words: Sequence[str], form_words: Sequence[str]) -> float:
        """Score of every typed word matching a distinct form word in order, else 0."""
        if not words or len(words) > len(form_words):
            return 0.0
        j = 0
        p = self.params
        for w in words:
            abbrev = w not in self._words and len(w) >= p.min_abbrev
            while j < len(form_words) and not (
                form_words[j] == w or (abbrev and form_words[j].startswith(w))
            ):
                j += 1
            if j == len(form_words):
                return 0.0
            j += 1
        return p.partial_base + p.partial_gain * len(words) / len(form_words)

    def scores(self, text: str) -> list[Candidate]:
        """Every class's best score for `text`, best first (classes scoring > 0)."""
        words = canonical_words(text)
        if not words:
            return []
        key = " ".join(words)
        fixed = self._correct(words)
        fixed_key = " ".join(fixed)
        best: dict[int, Candidate] = {}

        def offer(i: int, score: float, method: Method, form: str) -> None:
            cur = best.get(i)
            if cur is None or score > cur.score + 1e-9:
                best[i] = Candidate(self.classes[i].name, float(score), method, form)

        for k, score, method in (
            (key, 1.0, None),
            (" ".join(sorted(words)), 1.0, None),
            (fixed_key, 0.97, "typo"),
            (" ".join(sorted(fixed)), 0.97, "typo"),
        ):
            for i, f in self._by_key.get(k, ()):
                m: Method = method or ("alias" if f.source == "alias" else "exact")  # type: ignore[assignment]
                offer(i, score, m, f.text)
        rows: set[int] = set()
        for w in fixed:
            if w in self._rows_by_word:
                rows.update(self._rows_by_word[w])
            elif len(w) >= self.params.min_abbrev:
                for v in self._words:
                    if v.startswith(w):
                        rows.update(self._rows_by_word[v])
        for row in sorted(rows):
            i, f = self._form_rows[row]
            s = self._partial(fixed, f.key.split())
            if s > 0:
                offer(i, s, "partial", f.text)
        if any(c.score >= 1.0 for c in best.values()):
            # The same words as a form: no embedding (at most 0.99) can come within the
            # margin of it or change the decision, so the encoder is not asked (and need
            # not even be loaded).
            return sorted(best.values(), key=lambda c: (-c.score, c.cls))
        queries = list(dict.fromkeys([key, fixed_key]))
        matrix = self._form_matrix()
        if len(matrix):
            q = np.asarray(self.embed(queries), dtype=np.float32)
            sims = matrix @ q.T
            # An embedding alone is never as sure as the same words (at most 0.99), and the
            # typo-corrected text never surer than a typo match (0.97).
            caps = np.array([0.99] + [0.97] * (len(queries) - 1), dtype=np.float32)
            sims = np.minimum(sims, caps[None, :]).max(axis=1)
            for row in np.argsort(-sims)[:32]:
                i = int(self._owner[row])
                offer(i, float(sims[row]), "embedding", self._form_rows[row][1].text)
        return sorted(best.values(), key=lambda c: (-c.score, c.cls))

    def find_class(self, name: str) -> TargetClass:
        """The class a chosen name denotes (any of its forms, exactly); `UnknownClass` else."""
        hits = {i for i, _ in self._by_key.get(canonical(name), ())}
        if len(hits) != 1:
            raise UnknownClass(f"no class {name!r} in the vocabulary")
        return self.classes[hits.pop()]

    def resolve(self, text: str, choose: str | None = None) -> TargetResolution:
        """Resolve a typed target; `choose` names the class meant when the text is ambiguous.

        Never raises for ambiguity: the answer says `ambiguous` (see `require`). A text
        below the threshold is its own class, `known` False (it still runs: an
        open-vocabulary detector could see it).
        """
        hit = self._cache.get((text, choose))
        if hit is not None:
            return hit
        res = self._resolve(text, choose)
        if len(self._cache) > 4096:
            self._cache.clear()
        self._cache[(text, choose)] = res
        return res

    def _resolve(self, text: str, choose: str | None) -> TargetResolution:
        cands = self.scores(text)
        if choose is not None:
            c = self.find_class(choose)
            score = next((x.score for x in cands if x.cls == c.name), 0.0)
            return self._resolution(text, c, score, "chosen", tuple(cands[:5]))
        return self.decide(text, cands, self.params)

    def decide(
        self, text: str, cands: Sequence[Candidate], params: ResolverParams
    ) -> TargetResolution:
        """The resolution of scored candidates under `params` (threshold and margin)."""
        top = tuple(cands[:5])
        if not cands or cands[0].score < params.threshold:
            name = normalize_label(text)
            conf = cands[0].score if cands else 0.0
            return TargetResolution(text, name, name, (name,), conf, "unknown", False, False, top)
        first = cands[0]
        exact = ("exact", "alias")
        close = [
            x
            for x in cands
            if x.score >= params.threshold and first.score - x.score < params.margin
        ]
        ambiguous = len(close) > 1 and not (first.method in exact and close[1].method not in exact)
        c = self.classes[self._class_index[first.cls]]
        res = self._resolution(
            text, c, first.score, first.method, tuple(close) if ambiguous else top
        )
        return replace(res, ambiguous=ambiguous)

    def require(self, text: str, choose: str | None = None) -> TargetResolution:
        """`resolve`, raising `AmbiguousTarget` when the text is ambiguous."""
        r = self.resolve(text, choose)
        if r.ambiguous:
            raise AmbiguousTarget(r)
        return r

    def _resolution(
        self, text: str, c: TargetClass, score: float, method: Method, cands: tuple[Candidate, ...]
    ) -> TargetResolution:
        matches = tuple(dict.fromkeys(normalize_label(x) for x in c.detector_labels))
        known = bool(matches)
        if not matches:
            # no detector label: an open-vocabulary detector would be asked for the class
            matches = (c.name,)
        return TargetResolution(
            text, c.name, c.prior_class, matches, score, method, known, False, cands
        )


# ---- validation --------------------------------------------------------------------


@dataclass(frozen=True)
class ResolveCase:
    """One line of a validation or test list: a typed text and the acceptable answers.

    `expect` holds class names, "ambiguous" and/or "unknown".
    """

    text: str
    expect: tuple[str, ...]
    kind: str = ""

    def correct(self, r: TargetResolution) -> bool:
        """Ambiguous when "ambiguous" is accepted; "unknown": no detector label matches;
        a name: the class, or one of the detector labels that count as the target."""
        if r.ambiguous:
            return "ambiguous" in self.expect
        want = {canonical(e) for e in self.expect}
        if not r.known:
            return "unknown" in self.expect or canonical(r.cls) in want
        return canonical(r.cls) in want or any(canonical(m) in want for m in r.matches)


def accuracy(
    resolver: TargetResolver,
    cases: Sequence[ResolveCase],
    params: ResolverParams | None = None,
    scored: Sequence[Sequence[Candidate]] | None = None,
) -> tuple[float, list[tuple[ResolveCase, TargetResolution]]]:
    """The fraction of cases resolved acceptably, and each case's resolution."""
    p = params or resolver.params
    cands = scored if scored is not None else [resolver.scores(c.text) for c in cases]
    out = [(c, resolver.decide(c.text, s, p)) for c, s in zip(cases, cands, strict=True)]
    return (sum(c.correct(r) for c, r in out) / len(out) if out else 0.0), out


def fit_params(
    resolver: TargetResolver,
    cases: Sequence[ResolveCase],
    thresholds: Sequence[float] = tuple(np.round(np.arange(0.50, 0.951, 0.01), 2)),
    margins: Sequence[float] = tuple(np.round(np.arange(0.0, 0.101, 0.01), 2)),
) -> tuple[ResolverParams, float]:
    """Threshold and margin with the best accuracy on `cases` (a validation list).

    Among equally good settings: the margin is the smallest, the threshold the middle of
    the best run of thresholds (the most room on both sides).
    """
    scored = [resolver.scores(c.text) for c in cases]
    best_acc = -1.0
    best: list[tuple[float, float]] = []
    for m in margins:
        for t in thresholds:
            p = replace(resolver.params, threshold=float(t), margin=float(m))
            acc, _ = accuracy(resolver, cases, p, scored)
            if acc > best_acc + 1e-12:
                best_acc, best = acc, [(float(m), float(t))]
            elif abs(acc - best_acc) <= 1e-12:
                best.append((float(m), float(t)))
    m0 = min(m for m, _ in best)
    ts = sorted(t for m, t in best if m == m0)
    # the longest run of consecutive thresholds, then its middle
    runs: list[list[float]] = [[ts[0]]]
    for t in ts[1:]:
        if t - runs[-1][-1] <= 0.0100001:
            runs[-1].append(t)
        else:
            runs.append([t])
    run = max(runs, key=len)
    t0 = run[(len(run) - 1) // 2]
    return replace(resolver.params, threshold=t0, margin=m0), best_acc


# ---- rooms -------------------------------------------------------------------------


@dataclass(frozen=True)
class RoomResolution:
    """A room given by id or by name: the room id, or the candidates when unsure."""

    query: str
    room: str | None
    method: Literal["id", "label", "fuzzy", "embedding", "unknown", "ambiguous"]
    candidates: tuple[tuple[str, str, float], ...] = ()

    def did_you_mean(self) -> str:
        if not self.candidates:
            return ""
        names = ", ".join(f"{label!r} ({rid})" for rid, label, _ in self.candidates)
        return f"did you mean {names}?"


class UnknownRoom(ValueError):
    """A room that is no id or name of the site; the message says what it may have meant."""

    def __init__(self, resolution: RoomResolution, what: str = "room") -> None:
        self.resolution = resolution
        q = resolution.query
        head = (
            f"{what} {q!r} is ambiguous"
            if resolution.method == "ambiguous"
            else f"unknown {what} {q!r}"
        )
        hint = resolution.did_you_mean()
        super().__init__(head + (f"; {hint}" if hint else ""))


ROOM_ALIASES: tuple[tuple[str, ...], ...] = (
    ("restroom", "wc", "toilet", "toilets", "bathroom", "washroom", "lavatory", "loo"),
    ("kitchen", "kitchenette", "pantry", "tea point"),
    ("corridor", "hallway", "hall", "passage"),
    ("meeting room", "conference room", "boardroom"),
    ("reception", "lobby", "entrance", "front desk"),
    ("closet", "cupboard", "storeroom"),
    ("lab", "laboratory"),
)
"""Curated room-name synonyms (common British/American office usage), one group a line."""


def resolve_room(
    text: str,
    rooms: Sequence[tuple[str, str]],
    embed: Embed | None = None,
    threshold: float = 0.75,
    margin: float = 0.03,
) -> RoomResolution:
    """A room by exact id, else by label (case-insensitive, like targets), else candidates.

    `rooms` are (id, label) pairs. Label matching: canonical words equal (a unique room);
    then the words with curated room synonyms (`ROOM_ALIASES`) and typos corrected; then,
    with `embed`, the embedding similarity of the text to each label. Several rooms
    within `margin` make it ambiguous (e.g. "WC" on a site with two restrooms).
    """
    q = text.strip()
    ids = {rid for rid, _ in rooms}
    if q in ids:
        return RoomResolution(text, q, "id")
    lower = {rid.lower(): rid for rid in ids}
    if q.lower() in lower:
        return RoomResolution(text, lower[q.lower()], "id")
    key = canonical(q)
    by_label = [(rid, lbl) for rid, lbl in rooms if canonical(lbl) == key]
    if len(by_label) == 1:
        return RoomResolution(text, by_label[0][0], "label")
    if len(by_label) > 1:
        return RoomResolution(text, None, "ambiguous", tuple((r, lb, 1.0) for r, lb in by_label))
    syn = {w: g[0] for g in ROOM_ALIASES for n in g for w in [canonical(n)]}
    vocab = {w for _, lbl in rooms for w in canonical_words(lbl)} | {
        w for g in ROOM_ALIASES for n in g for w in canonical_words(n)
    }

    def norm(words: Sequence[str]) -> list[str]:
        out = []
        for w in words:
            if w not in vocab and len(w) >= 4 and w.isalpha():
                m = difflib.get_close_matches(w, vocab, n=1, cutoff=0.8)
                w = m[0] if m else w
            out.append(syn.get(w, w))
        return out

    qn = norm(canonical_words(q))
    scored: list[tuple[str, str, float]] = []
    for rid, lbl in rooms:
        ln = norm(canonical_words(lbl))
        if not qn or not ln:
            s = 0.0
        elif qn == ln:
            s = 0.97
        elif all(w in ln for w in qn):
            s = 0.8 + 0.15 * len(qn) / len(ln)
        else:
            s = difflib.SequenceMatcher(None, " ".join(qn), " ".join(ln)).ratio() * 0.9
        scored.append((rid, lbl, s))
    if embed is not None and rooms:
        vecs = embed([" ".join(qn), *[canonical(lbl) for _, lbl in rooms]])
        sims = vecs[1:] @ vecs[0]
        # the embedding only rescues names the words do not match: it must not break a
        # tie between rooms the words fit equally ("WC" and two restrooms)
        scored = [
            (rid, lbl, s if s >= threshold else max(s, float(sim)))
            for (rid, lbl, s), sim in zip(scored, sims, strict=True)
        ]
    scored.sort(key=lambda x: -x[2])
    if not scored or scored[0][2] < threshold:
        return RoomResolution(text, None, "unknown", tuple(scored[:3]))
    close = [x for x in scored if scored[0][2] - x[2] < margin]
    if len(close) > 1:
        return RoomResolution(text, None, "ambiguous", tuple(close[:5]))
    return RoomResolution(text, scored[0][0], "fuzzy", tuple(scored[:3]))


__all__ = [
    "AliasGroup",
    "AmbiguousTarget",
    "Candidate",
    "ResolveCase",
    "ResolverParams",
    "RoomResolution",
    "TargetClass",
    "TargetResolution",
    "TargetResolver",
    "UnknownClass",
    "UnknownRoom",
    "accuracy",
    "canonical",
    "canonical_words",
    "fit_params",
    "normalize_label",
    "resolve_room",
]
