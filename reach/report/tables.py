"""The paper's tables: builders (pure functions of the evaluation outputs) and renderers.

A :class:`Table` holds typed cells (numbers stay numbers until rendering), so one table renders
to Markdown, LaTeX (booktabs) and CSV with the same content:

* numbers in mm / deg: 2 decimals; p-values: 3 significant digits, scientific below 1e-3;
* a missing input (a model not evaluated yet, a null metric) renders as ``—`` (CSV: empty);
  :data:`NA` marks a cell that does not apply (the reference row's own p-value), rendered empty;
* columns marked ``best`` bold their smallest value (Markdown ``**x**``, LaTeX ``\\textbf{x}``).

Inputs of the builders: ``metrics`` maps a model name to its ``reports/metrics/<name>.json``
dict (or None when missing); ``per_clip`` maps a model name to its per-clip DataFrame
(``pipeline/eval/<name>/per_clip.parquet``: one row per (take, 1-s clip), metric columns in mm /
deg) or None. p-values are Welch one-tailed tests of H1 "the full model's per-clip mean error is
lower" (:func:`reach.stats.welch_one_tailed`).
"""

from __future__ import annotations

import csv
import io
import logging
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from reach import variants as V
from reach.stats import welch_one_tailed

log = logging.getLogger(__name__)

MISSING = "—"

FULL_MODEL = V.REACH_NET
FULL_LABEL = "REACH-Net (ours)"
#: (model name, label, group): rows of the baseline and distance tables; a rule between groups
#: (image-based baselines, Body2Hands, the trivial mean pose).
BASELINES: tuple[tuple[str, str, int], ...] = (
    *((n, label, 1 if n == "body2hands" else 0) for n, label in V.BASELINES.items()),
    (V.MEAN_POSE, "Mean pose (trivial)", 2),
)
ABLATIONS: tuple[tuple[str, str], ...] = tuple(V.ABLATIONS.items())
CROSS_ROOM = V.CROSS_ROOM
BINS: tuple[tuple[str, str], ...] = (
    ("near", "Near (< 4 m)"),
    ("medium", "Medium (4–8 m)"),
    ("distant", "Distant (> 8 m)"),
)
#: Every model a report reads, in table order.
MODEL_NAMES: tuple[str, ...] = (
    tuple(n for n, _, _ in BASELINES) + (FULL_MODEL,) + tuple(n for n, _ in ABLATIONS) + (CROSS_ROOM,)
)
#: Names in the report's README and figures.
LABELS: dict[str, str] = {
    **{n: lab for n, lab, _ in BASELINES},
    FULL_MODEL: FULL_LABEL,
    **dict(ABLATIONS),
    CROSS_ROOM: "REACH-Net (cross-room)",
}


class _NotApplicable:
    """A cell that has no meaning for its row (renders empty, never as a missing value)."""

    def __repr__(self) -> str:
        return "NA"


NA = _NotApplicable()


@dataclass(frozen=True)
class Column:
    """A table column: ``key`` into the row dicts, ``header`` text, ``kind`` one of ``text``,
    ``num`` (2 decimals), ``int``, ``p`` (p-value), ``pm`` (``(mean, std)`` as mean ± std);
    ``best``: bold the smallest value (for ``pm`` the smallest mean)."""

    key: str
    header: str
    kind: str = "num"
    best: bool = False

    def __post_init__(self) -> None:
        if self.kind not in ("text", "num", "int", "p", "pm"):
            raise ValueError(f"Column {self.key!r}: kind must be text, num, int, p or pm, got {self.kind!r}")


@dataclass(frozen=True)
class Table:
    """``name`` (file stem), ``caption`` (LaTeX caption, plain text), ``columns``, ``rows`` (one
    dict per row keyed by column key; a value None is missing, :data:`NA` not applicable) and
    ``rules`` (row indices that get a ``\\midrule`` above them in LaTeX)."""

    name: str
    caption: str
    columns: tuple[Column, ...]
    rows: tuple[Mapping[str, Any], ...]
    rules: tuple[int, ...] = ()


# ------------------------------------------------------------------------------------------------
# number formatting


def _finite(x: Any) -> float | None:
    if x is None or x is NA or isinstance(x, (str, bool)):
        return None
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def fmt_num(x: Any, decimals: int = 2) -> str:
    """``x`` with ``decimals`` decimals; ``—`` when missing or not finite."""
    v = _finite(x)
    return MISSING if v is None else f"{v:.{decimals}f}"


def fmt_p(p: Any) -> str:
    """A p-value with 3 significant digits (``0.0223``, ``0.500``), scientific below 1e-3
    (``1.23e-05``); ``—`` when missing."""
    v = _finite(p)
    if v is None:
        return MISSING
    if v < 1e-3:
        return f"{v:.2e}"
    v = float(f"{v:.3g}")
    decimals = max(0, 2 - math.floor(math.log10(v)))
    return f"{v:.{decimals}f}"


def _fmt_int(x: Any) -> str:
    v = _finite(x)
    return MISSING if v is None else str(int(round(v)))


def _value(row: Mapping[str, Any], col: Column) -> float | None:
    """The number a ``best`` comparison uses."""
    v = row.get(col.key)
    if col.kind == "pm":
        v = v[0] if isinstance(v, tuple) else None
    return _finite(v)


def best_cells(table: Table) -> set[tuple[int, str]]:
    """``(row index, column key)`` of every cell to bold: per ``best`` column, the rows holding
    the smallest finite value (ties all bold)."""
    out = set()
    for col in table.columns:
        if not col.best:
            continue
        vals = [(i, _value(r, col)) for i, r in enumerate(table.rows)]
        vals = [(i, v) for i, v in vals if v is not None]
        if vals:
            lo = min(v for _, v in vals)
            out |= {(i, col.key) for i, v in vals if v == lo}
    return out


# ------------------------------------------------------------------------------------------------
# rendering

_TEX_ESCAPES = {
    "\\": r"\textbackslash{}",
    "&": r"\&",
    "%": r"\%",
    "$": r"\$",
    "#": r"\#",
    "_": r"\_",
    "{": r"\{",
    "}": r"\}",
    "~": r"\textasciitilde{}",
    "^": r"\textasciicircum{}",
    "—": "---",
    "–": "--",
    "±": r"$\pm$",
    "→": r"$\rightarrow$",
    "×": r"$\times$",
    "°": r"$^\circ$",
    "<": r"$<$",
    ">": r"$>$",
    "≥": r"$\geq$",
    "≤": r"$\leq$",
    "²": r"$^2$",
}


def tex_escape(text: str) -> str:
    """Plain text -> LaTeX text (specials escaped, the few non-ASCII symbols we use mapped)."""
    return "".join(_TEX_ESCAPES.get(ch, ch) for ch in str(text))


def _md_escape(text: str) -> str:
    return str(text).replace("|", "\\|")


def _cell(value: Any, col: Column, bold: bool, style: str) -> str:
    """One cell in ``style`` ``md`` or ``tex``."""
    if value is NA:
        return ""
    if style == "md":
        b = (lambda s: f"**{s}**") if bold else (lambda s: s)
    else:
        b = (lambda s: f"\\textbf{{{s}}}") if bold else (lambda s: s)
    if col.kind == "text":
        if value is None:
            return MISSING if style == "md" else "---"
        return _md_escape(value) if style == "md" else tex_escape(value)
    if col.kind == "pm":
        mean, std = value if isinstance(value, tuple) else (None, None)
        if _finite(mean) is None:
            return MISSING if style == "md" else "---"
        text = b(fmt_num(mean))
        if _finite(std) is not None:
            text += (" ± " if style == "md" else r" $\pm$ ") + fmt_num(std)
        return text
    if col.kind == "p":
        text = fmt_p(value)
        if style == "tex" and "e" in text:
            mant, exp = text.split("e")
            text = f"${mant}\\times10^{{{int(exp)}}}$"
    else:
        text = _fmt_int(value) if col.kind == "int" else fmt_num(value)
    if text == MISSING:
        return MISSING if style == "md" else "---"
    return b(text)


def to_markdown(table: Table) -> str:
    """GitHub Markdown: header, alignment row (text left, numbers right), one line per row."""
    bold = best_cells(table)
    lines = [
        "| " + " | ".join(_md_escape(c.header) for c in table.columns) + " |",
        "|" + "|".join(":---" if c.kind == "text" else "---:" for c in table.columns) + "|",
    ]
    for i, row in enumerate(table.rows):
        lines.append(
            "| " + " | ".join(_cell(row.get(c.key), c, (i, c.key) in bold, "md") for c in table.columns) + " |"
        )
    return "\n".join(lines) + "\n"


def to_latex(table: Table) -> str:
    """A ``table`` float with a booktabs ``tabular`` (``\\toprule``/``\\midrule``/``\\bottomrule``),
    caption and ``\\label{tab:<name>}``; ``\\input`` it (needs ``\\usepackage{booktabs}``)."""
    bold = best_cells(table)
    spec = "".join("l" if c.kind == "text" else "r" for c in table.columns)
    lines = [
        "% Generated by `reach report`; do not edit.",
        r"\begin{table}[t]",
        r"    \centering",
        f"    \\begin{{tabular}}{{@{{}}{spec}@{{}}}}",
        r"        \toprule",
        "        " + " & ".join(tex_escape(c.header) for c in table.columns) + r" \\",
        r"        \midrule",
    ]
    for i, row in enumerate(table.rows):
        if i in table.rules and i > 0:
            lines.append(r"        \midrule")
        lines.append(
            "        " + " & ".join(_cell(row.get(c.key), c, (i, c.key) in bold, "tex") for c in table.columns) + r" \\"
        )
    lines += [
        r"        \bottomrule",
        r"    \end{tabular}",
        f"    \\caption{{{tex_escape(table.caption)}}}",
        f"    \\label{{tab:{table.name}}}",
        r"\end{table}",
    ]
    return "\n".join(lines) + "\n"


def _csv_number(v: Any, kind: str) -> str:
    f = _finite(v)
    if f is None:
        return ""
    return str(int(round(f))) if kind == "int" else format(f, ".10g")


def to_csv(table: Table) -> str:
    """CSV with full-precision numbers (10 significant digits), missing/not-applicable cells
    empty, a ``pm`` column split into ``<header>`` and ``<header> std``; ``\\n`` line ends."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    header = []
    for c in table.columns:
        header += [c.header, f"{c.header} std"] if c.kind == "pm" else [c.header]
    w.writerow(header)
    for row in table.rows:
        cells = []
        for c in table.columns:
            v = row.get(c.key)
            if c.kind == "text":
                cells.append("" if v is None or v is NA else str(v))
            elif c.kind == "pm":
                mean, std = v if isinstance(v, tuple) else (None, None)
                cells += [_csv_number(mean, "num"), _csv_number(std, "num")]
            else:
                cells.append(_csv_number(v, c.kind))
        w.writerow(cells)
    return buf.getvalue()


RENDERERS = {"md": to_markdown, "tex": to_latex, "csv": to_csv}


# ------------------------------------------------------------------------------------------------
# builders


def metric(metrics: Mapping[str, Any] | None, key: str) -> float | None:
    """``metrics[key]`` as a finite float, or None (no file, no key, null, NaN)."""
    return None if metrics is None else _finite(metrics.get(key))


def welch_p(per_clip: Mapping[str, Any], model: str, column: str, reference: str = FULL_MODEL) -> float | None:
    """Welch one-tailed p of H1 "``reference``'s per-clip ``column`` mean is lower than
    ``model``'s"; None (with a warning) when either frame is missing or has < 2 finite clips."""
    ref, other = per_clip.get(reference), per_clip.get(model)
    if ref is None or other is None:
        return None
    try:
        _, p = welch_one_tailed(np.asarray(ref[column], float), np.asarray(other[column], float))
    except (ValueError, KeyError) as err:
        log.warning("p-value %s vs %s on %s: %s; showing %s", reference, model, column, err, MISSING)
        return None
    return p


def _method_rows(
    metrics: Mapping[str, Mapping | None], row: Callable[[str, Mapping | None], dict]
) -> tuple[tuple[dict, ...], tuple[int, ...]]:
    """The rows of the per-method tables: the baselines, then REACH-Net, each ``{"method": label}``
    plus ``row(name, its metrics)``; and the indices of the rows that start a new group."""
    rows, rules, group = [], [], None
    for name, label, g in BASELINES + ((FULL_MODEL, FULL_LABEL, 3),):
        if group is not None and g != group:
            rules.append(len(rows))
        group = g
        rows.append({"method": label, **row(name, metrics.get(name))})
    return tuple(rows), tuple(rules)


def baselines_table(metrics: Mapping[str, Mapping | None], per_clip: Mapping[str, Any]) -> Table:
    """Table 2 of the paper: PA-MPJPE (mm) and joint-angle error (deg) of the baselines, the
    trivial mean-pose predictor and REACH-Net, with Welch p-values of REACH-Net vs each row."""
    cols = (
        Column("method", "Method", "text"),
        Column("pa", "PA-MPJPE (mm)", best=True),
        Column("ja", "Joint angles (deg)", best=True),
        Column("p_pa", "p (PA)", "p"),
        Column("p_ja", "p (angles)", "p"),
    )

    def row(name: str, m: Mapping | None) -> dict:
        is_ref = name == FULL_MODEL
        return {
            "pa": metric(m, "pa_mpjpe_mm"),
            "ja": metric(m, "joint_angle_deg"),
            "p_pa": NA if is_ref else welch_p(per_clip, name, "pa_mpjpe_mm"),
            "p_ja": NA if is_ref else welch_p(per_clip, name, "joint_angle_deg"),
        }

    rows, rules = _method_rows(metrics, row)
    return Table(
        "baselines",
        "Hand pose accuracy of REACH-Net and the baselines on the test split "
        "(p: Welch's one-tailed t-test of REACH-Net's per-clip errors being lower).",
        cols,
        rows,
        rules,
    )


def placement_table(metrics: Mapping[str, Mapping | None], per_clip: Mapping[str, Any]) -> Table:
    """What the paper's two metrics align away, for the same models: MPJPE of the root-relative
    joints posed with each model's world orientation (mm), the world orientation error (deg, mean)
    and the world wrist's error (mm, median: one view's wrong depth puts a wrist metres away), with
    the Welch p of REACH-Net's per-clip MPJPE being lower; the baselines' rows, then REACH-Net's
    ablations'. The mean pose's wrist is the annotation's hand keypoint
    (:func:`reach.prediction.predict_mean_pose`)."""
    cols = (
        Column("method", "Method", "text"),
        Column("mpjpe", "MPJPE (mm)", best=True),
        Column("orient", "Orientation (deg)", best=True),
        Column("wrist", "Wrist, median (mm)", best=True),
        Column("p_mpjpe", "p (MPJPE)", "p"),
    )

    def row(name: str, m: Mapping | None) -> dict:
        return {
            "mpjpe": metric(m, "mpjpe_mm"),
            "orient": metric(m, "global_orient_deg"),
            "wrist": metric(m, "wrist_mm_median"),
            "p_mpjpe": NA if name == FULL_MODEL else welch_p(per_clip, name, "mpjpe_mm"),
        }

    rows, rules = _method_rows(metrics, row)
    ablations = tuple({"method": label, **row(name, metrics.get(name))} for name, label in ABLATIONS)
    return Table(
        "placement",
        "Hands in the world on the test split: MPJPE with each model's world orientation, the "
        "orientation error and the wrist's median error, for the baselines, REACH-Net and its "
        "ablations (p: Welch's one-tailed t-test of REACH-Net's per-clip MPJPE being lower).",
        cols,
        rows + ablations,
        (*rules, len(rows)),
    )


def distance_table(metrics: Mapping[str, Mapping | None]) -> Table:
    """Table 3: PA-MPJPE (mm) per distance bin (from the hand to the camera the model sees it
    from, each camera of a take in turn, :mod:`reach.evaluation`: Near < 4 m, Medium 4–8 m,
    Distant > 8 m) and the number of samples per bin."""
    cols = (
        Column("method", "Method", "text"),
        *(Column(b, label, best=True) for b, label in BINS),
        *(Column(f"n_{b}", f"n {label.split(' ')[0]}", "int") for b, label in BINS),
    )

    def row(name: str, m: Mapping | None) -> dict:
        return {
            **{b: metric(m, f"pa_mpjpe_mm_{b}") for b, _ in BINS},
            **{f"n_{b}": metric(m, f"n_{b}") for b, _ in BINS},
        }

    rows, rules = _method_rows(metrics, row)
    return Table(
        "distance",
        "PA-MPJPE (mm) per hand-to-camera distance range, with the number of (frame, hand, camera) samples per"
        " range: every camera of a test take is in turn the one a single-view model sees, or a multiview"
        " model's reference camera.",
        cols,
        rows,
        rules,
    )


def ablations_table(metrics: Mapping[str, Mapping | None], per_clip: Mapping[str, Any]) -> Table:
    """Table 5: mean ± std over samples of PA-MPJPE (mm) and joint angles (deg) with one component
    removed, and Welch p-values of the full model vs each variant."""
    cols = (
        Column("variant", "Variant", "text"),
        Column("pa", "PA-MPJPE (mm)", "pm", best=True),
        Column("ja", "Joint angles (deg)", "pm", best=True),
        Column("p_pa", "p (PA)", "p"),
        Column("p_ja", "p (angles)", "p"),
    )
    rows = []
    for name, label in ABLATIONS + ((FULL_MODEL, "Full model (ours)"),):
        m = metrics.get(name)
        is_ref = name == FULL_MODEL
        rows.append(
            {
                "variant": label,
                "pa": (metric(m, "pa_mpjpe_mm"), metric(m, "pa_mpjpe_mm_std")),
                "ja": (metric(m, "joint_angle_deg"), metric(m, "joint_angle_deg_std")),
                "p_pa": NA if is_ref else welch_p(per_clip, name, "pa_mpjpe_mm"),
                "p_ja": NA if is_ref else welch_p(per_clip, name, "joint_angle_deg"),
            }
        )
    return Table(
        "ablations",
        "Ablations of REACH-Net: mean and standard deviation of the errors over "
        "samples with each component removed (p: Welch's one-tailed t-test, full model lower).",
        cols,
        tuple(rows),
        (len(ABLATIONS),),
    )


def room_subset(per_frame: Any, room: str) -> dict[str, float | None]:
    """Means of ``pa_mpjpe_mm`` and ``joint_angle_deg`` (and the sample count) over the rows of a
    per-frame DataFrame (one row per (take, reference frame, hand)) with ``room == room``."""
    if per_frame is None:
        return {"pa": None, "ja": None, "n": None}
    sel = per_frame[per_frame["room"].astype(str) == room]
    if len(sel) == 0:
        log.warning(
            "generalisation: the full model's per-frame results hold no rows of room %r; showing %s", room, MISSING
        )
        return {"pa": None, "ja": None, "n": None}
    pa = np.asarray(sel["pa_mpjpe_mm"], float)
    ja = np.asarray(sel["joint_angle_deg"], float)
    return {
        "pa": _finite(np.nanmean(pa)) if np.isfinite(pa).any() else None,
        "ja": _finite(np.nanmean(ja)) if np.isfinite(ja).any() else None,
        "n": int(np.isfinite(pa).sum()),
    }


def generalisation_table(
    metrics: Mapping[str, Mapping | None], full_per_frame: Any, arctic: Mapping | None, room: str = "living_b"
) -> Table:
    """Cross-room (REACH-Net trained without ``room``, tested on ``room``'s test takes) vs the
    full model restricted to ``room``, and ARCTIC zero-shot MPJPE-RA (mm; PA-MPJPE too where
    ``arctic.json`` has it) with the mean-pose reference where it has that."""
    cols = (
        Column("setting", "Evaluation", "text"),
        Column("pa", "PA-MPJPE (mm)"),
        Column("ja", "Joint angles (deg)"),
        Column("ra", "MPJPE-RA (mm)"),
        Column("n", "Samples", "int"),
    )
    cross = metrics.get(CROSS_ROOM)
    same = room_subset(full_per_frame, room)
    rows = (
        {
            "setting": f"REACH-Net trained on all rooms, tested on {room}",
            "pa": same["pa"],
            "ja": same["ja"],
            "ra": NA,
            "n": same["n"],
        },
        {
            "setting": f"REACH-Net trained without {room} (cross-room), tested on {room}",
            "pa": metric(cross, "pa_mpjpe_mm"),
            "ja": metric(cross, "joint_angle_deg"),
            "ra": NA,
            "n": metric(cross, "n_samples"),
        },
        {
            "setting": "ARCTIC zero-shot: REACH-Net",
            "pa": metric(arctic, "pa_mpjpe_mm"),
            "ja": NA,
            "ra": metric(arctic, "mpjpe_ra_mm"),
            "n": metric(arctic, "n_frames"),
        },
        {
            "setting": "ARCTIC: mean pose (reference)",
            "pa": NA,
            "ja": NA,
            "ra": metric(arctic, "mean_pose_mpjpe_ra_mm"),
            "n": metric(arctic, "n_frames"),
        },
    )
    return Table(
        "generalisation",
        f"Generalisation: a new room ({room}, unseen in training) and the ARCTIC "
        "dataset without fine-tuning (MPJPE-RA: wrist-aligned MPJPE).",
        cols,
        rows,
        (2,),
    )


_INT_KEYS = {"chest_cameras_not_posed", "manual_frames", "sync_cameras_failed"}
_PAPER_ANNOTATION = {"manual_mpjpe_mm": "30.60 / 11.30", "annotation_velocity_deg_per_frame": "3.96"}


def _annotation_rows() -> list[tuple[str, str, str | None]]:
    from reach.annotate.accuracy import TABLE_ROWS  # the annotation stage's own labels

    return list(TABLE_ROWS) + [("Manually annotated frames", "manual_frames", None)]


def annotation_table(annotation: Mapping | None) -> Table:
    """Accuracy of the automatic annotation against the twin's truth (``annotation.json``), with
    the paper's values where it states them."""

    def one(key: str) -> str:
        v = metric(annotation, key)
        return MISSING if v is None else (str(int(round(v))) if key in _INT_KEYS else f"{v:.2f}")

    rows = []
    for label, a, b in _annotation_rows():
        text = one(a) + ("" if b is None else f" / {one(b)}")
        rows.append({"quantity": label, "value": text, "paper": _PAPER_ANNOTATION.get(a, NA)})
    cols = (Column("quantity", "Quantity", "text"), Column("value", "Value", "text"), Column("paper", "Paper", "text"))
    return Table(
        "annotation_accuracy", "Accuracy of the automatic hand annotation against the ground truth.", cols, tuple(rows)
    )


def dataset_table(twin: Mapping | None, manifest: Mapping | None, captures: Mapping | None) -> Table:
    """Dataset statistics: ``twin`` (``reports/twin_stats.json``), ``manifest`` (the tokens'
    ``manifest.json``: ``splits`` subject -> split, ``parts`` "<split>/<room>" -> rows, takes,
    views_ok) and ``captures`` (see :func:`reach.report.run.capture_summary`: ``cameras``
    sorted list of room-camera counts, ``duration_s`` total, ``takes``)."""

    def num(d, key, fmt="{:.0f}") -> str:
        v = metric(d, key)
        return MISSING if v is None else fmt.format(v)

    parts = dict(manifest.get("parts", {})) if manifest else {}
    rooms = sorted({k.split("/", 1)[1] for k in parts if "/" in k})
    cams = sorted(set(captures["cameras"])) if captures and captures.get("cameras") else []
    rows = [
        ("Subjects", num(twin, "subjects")),
        ("Takes", num(twin, "takes")),
        ("Rooms", num(twin, "rooms") + (f" ({', '.join(rooms)})" if rooms else "")),
        (
            "Room cameras per take",
            MISSING if not cams else (str(cams[0]) if len(cams) == 1 else f"{cams[0]}–{cams[-1]}"),
        ),
        ("Room video frames (all cameras)", num(twin, "room_frames")),
        ("Chest video frames (both cameras)", num(twin, "chest_frames")),
        (
            "Recorded duration (s, all takes)",
            MISSING if not captures or captures.get("duration_s") is None else f"{captures['duration_s']:.1f}",
        ),
    ]
    rows += [
        ("Hand-pose labels (grasps and gestures)", num(twin, "grasp_labels")),
        ("Commonest hand-pose label, share of hand-frames", num(twin, "grasp_top_share", "{:.2f}")),
        ("Finger joint spread (deg, RMS about the mean, per joint)", num(twin, "hand_theta_spread_deg", "{:.1f}")),
        ("Mean pose PA-MPJPE on the test split (mm)", num(twin, "mean_pose_pa_mpjpe_test_mm", "{:.1f}")),
    ]
    for b, label in BINS:
        key = f"hand_px_{b}_" + {"near": "lt4m", "medium": "4to8m", "distant": "gt8m"}[b]
        n = metric(twin, key + "_count")
        val = (
            MISSING
            if n is None
            else (
                f"{num(twin, key + '_p50', '{:.1f}')} ({num(twin, key + '_p10', '{:.1f}')}–{num(twin, key + '_p90', '{:.1f}')})"
                f", {int(n)} views"
            )
        )
        rows.append((f"Hand size in room views, {label} (px, median (p10–p90))", val))
    rows.append(
        (
            "Hand size in room views at 4 m / 8 m (px, median; the paper: about 40 / 20)",
            f"{num(twin, 'hand_px_at_4m_p50', '{:.1f}')} / {num(twin, 'hand_px_at_8m_p50', '{:.1f}')}",
        )
    )
    rows.append(
        (
            "Test hand-frames per distance bin (near / medium / distant, share)",
            " / ".join(num(twin, f"test_share_{b}", "{:.2f}") for b in ("near_lt4m", "medium_4to8m", "distant_gt8m")),
        )
    )
    slots = sorted(
        {
            int(k.rsplit("cam", 1)[1])
            for k in (twin or {})
            if k.startswith("occluded_") and k.rsplit("cam", 1)[1].isdigit()
        }
    )
    for s in slots:
        rows.append(
            (
                f"Occluded share, room camera {s} (left / right hand)",
                f"{num(twin, f'occluded_left_cam{s}', '{:.2f}')} / {num(twin, f'occluded_right_cam{s}', '{:.2f}')}",
            )
        )
    splits = dict(manifest.get("splits", {})) if manifest else {}
    for split in ("train", "val", "test"):
        sel = [v for k, v in sorted(parts.items()) if k.split("/", 1)[0] == split]
        if not sel and not splits:
            rows.append((f"Split {split}: subjects / takes / views (person found)", MISSING))
            continue
        n_sub = sum(1 for v in splits.values() if v == split)
        n_rows = sum(int(v.get("rows", 0)) for v in sel)
        ok = sum(int(v.get("views_ok", 0)) for v in sel)
        share = f" ({100 * ok / n_rows:.1f} %)" if n_rows else ""
        rows.append(
            (
                f"Split {split}: subjects / takes / views (person found)",
                f"{n_sub} / {sum(int(v.get('takes', 0)) for v in sel)} / {n_rows}{share}",
            )
        )
    if manifest and manifest.get("labels"):
        rows.append(("Training labels", str(manifest["labels"])))
    cols = (Column("quantity", "Quantity", "text"), Column("value", "Value", "text"))
    return Table(
        "dataset",
        "Dataset statistics (views: reference frames x room cameras).",
        cols,
        tuple({"quantity": q, "value": v} for q, v in rows),
    )


def per_take_table(per_frame: Mapping[str, Any], activities: Mapping[str, str] | None) -> Table:
    """PA-MPJPE (mm) of every method per test take and hand, the mean over that hand's frames
    (``<model>/per_frame.parquet``: ``take``, ``hand``, ``pa_mpjpe_mm``): where the methods part,
    which the test split's single mean hides. ``activities``: ``{take: activity}`` for the headers."""
    keys = sorted(
        {(str(t), str(h)) for df in per_frame.values() if df is not None for t, h in zip(df["take"], df["hand"])}
    )
    acts = activities or {}
    cols = (Column("method", "Method", "text"),) + tuple(
        Column(f"{t}/{h}", f"{t}{f' ({acts[t]})' if t in acts else ''}, {h}", best=True) for t, h in keys
    )

    def row(_name: str, df: Any) -> dict:
        if df is None:
            return {f"{t}/{h}": None for t, h in keys}
        means = df.groupby(["take", "hand"])["pa_mpjpe_mm"].mean()
        return {f"{t}/{h}": _finite(means.get((t, h))) for t, h in keys}

    rows, rules = _method_rows(per_frame, row)
    return Table(
        "per_take", "PA-MPJPE (mm) per test take and hand: the mean over the hand's frames.", cols, rows, rules
    )


def all_tables(
    metrics: Mapping[str, Mapping | None],
    per_clip: Mapping[str, Any],
    full_per_frame: Any,
    arctic: Mapping | None,
    annotation: Mapping | None,
    twin: Mapping | None,
    manifest: Mapping | None,
    captures: Mapping | None,
    room: str = "living_b",
    per_frame: Mapping[str, Any] | None = None,
) -> list[Table]:
    """Every table of the report, in README order (``per_frame``: the methods' per-frame errors,
    :func:`per_take_table`)."""
    activities = None if captures is None else captures.get("activities")
    return [
        baselines_table(metrics, per_clip),
        placement_table(metrics, per_clip),
        per_take_table(per_frame or {}, activities),
        distance_table(metrics),
        ablations_table(metrics, per_clip),
        generalisation_table(metrics, full_per_frame, arctic, room),
        annotation_table(annotation),
        dataset_table(twin, manifest, captures),
    ]


def render(table: Table) -> dict[str, str]:
    """``{"md": …, "tex": …, "csv": …}`` for one table."""
    return {ext: fn(table) for ext, fn in RENDERERS.items()}


__all__ = [
    "MISSING",
    "NA",
    "Column",
    "Table",
    "fmt_num",
    "fmt_p",
    "best_cells",
    "tex_escape",
    "to_markdown",
    "to_latex",
    "to_csv",
    "render",
    "metric",
    "welch_p",
    "baselines_table",
    "placement_table",
    "distance_table",
    "ablations_table",
    "per_take_table",
    "generalisation_table",
    "annotation_table",
    "dataset_table",
    "all_tables",
    "room_subset",
    "BASELINES",
    "ABLATIONS",
    "FULL_MODEL",
    "CROSS_ROOM",
    "MODEL_NAMES",
    "LABELS",
]
