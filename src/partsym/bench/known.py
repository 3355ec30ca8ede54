"""Score a detection against a known case (:mod:`partsym.datasets.known`).

The detection's regions are cloud point indices; ``cloud.face`` gives each
point's source face, so the case's per-face piece labels label the points. For
every expected symmetry, every detected symmetry is a candidate: its regions
(grown ones by default) are matched one to one to the pieces by the Hungarian
method (:func:`scipy.optimize.linear_sum_assignment`) on IoU, and a piece left
without a region gets IoU and coverage 0. The candidate reported is the first
that passes the case's :class:`~partsym.datasets.known.Criterion`, else the one
with the highest mean IoU (ties: the region count closest to the piece count,
then the lower index). An expected symmetry passes when its match meets the
criterion and, with ``name_group``, its group is named as expected; the detection
passes when every one does, the expected symmetries are the first reported
(``ranked_first``) and no more than ``at_most`` are (``CaseScore.problems`` says
which check failed).

**Measured by points**: IoU and coverage count cloud points. The cloud is an
area-uniform sample of the mesh, so a point count is an unbiased estimate of
area, independent of the tessellation (a face-area measure would have to decide
when a face counts as covered); the standard error of a fraction ``p`` of a piece
of ``m`` points is ``sqrt(p (1 - p) / m)``, 0.6 % for a cube face (2700 of 16384
points) at ``p = 0.9``.

:func:`score_detection` takes a :class:`~partsym.detect.detector.Detection`, or
any object with ``cloud.face`` and ``symmetries`` whose items have ``regions``
and ``growth`` (``None`` or with ``regions``); a ``group``, when present, names
the detected group (:class:`partsym.detect.groups.SymmetryGroup`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import linear_sum_assignment

from partsym.datasets.known import Criterion, ExpectedSymmetry, KnownCase
from partsym.errors import InputError

__all__ = [
    "CaseScore",
    "SymmetryScore",
    "match_pieces",
    "names_match",
    "piece_overlap",
    "score_detection",
]


@dataclass
class SymmetryScore:
    """How well one expected symmetry was found.

    Attributes
    ----------
    name : str
        The expected symmetry's name ("faces", "legs", ...).
    kind : str
        The group it is expected to be.
    expected : int
        Its pieces ``P``.
    found : int
        Regions of the reported detected symmetry (0 when there is none).
    symmetry : int or None
        Index of that symmetry in ``detection.symmetries``.
    detected_kind : str or None
        Its group's name (:func:`partsym.detect.groups.identify_group`).
    name_ok : bool
        Whether that name is the expected one (``kind``; scales within 5 %).
    iou : (P,) float64
        Per piece, with its matched region; 0 when unmatched.
    coverage : (P,) float64
        Fraction of each piece's points inside its matched region; 0 when unmatched.
    region : (P,) int64
        The region matched to each piece, ``-1`` for none.
    passed : bool
    """

    name: str
    kind: str
    expected: int
    found: int
    symmetry: int | None
    detected_kind: str | None
    iou: np.ndarray
    coverage: np.ndarray
    region: np.ndarray
    passed: bool
    name_ok: bool = False

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return {
            "name_ok": self.name_ok,
            "name": self.name,
            "kind": self.kind,
            "expected": self.expected,
            "found": self.found,
            "symmetry": self.symmetry,
            "detected_kind": self.detected_kind,
            "iou": [round(float(x), 4) for x in self.iou],
            "coverage": [round(float(x), 4) for x in self.coverage],
            "region": [int(x) for x in self.region],
            "passed": self.passed,
        }


@dataclass
class CaseScore:
    """A detection of one known case, scored.

    Attributes
    ----------
    case : str
    criterion : str
        The criterion in words, per expected symmetry.
    detected : int
        Symmetries the detection reported.
    likenesses : int
        Of those, likenesses (ranked last, marked; :mod:`partsym.detect.significance`).
    regions : list of int
        Region count of each detected symmetry.
    symmetries : list of SymmetryScore
        One per expected symmetry.
    grown : bool
        Whether grown regions were scored.
    passed : bool
        Every expected symmetry passed, and the case's ranking and count held.
    problems : list of str
        Why it did not pass, in words (empty when it passed).
    """

    case: str
    criterion: str
    detected: int
    regions: list[int]
    symmetries: list[SymmetryScore]
    grown: bool
    passed: bool
    problems: list[str] = field(default_factory=list)
    likenesses: int = 0

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return {
            "case": self.case,
            "criterion": self.criterion,
            "detected": self.detected,
            "likenesses": self.likenesses,
            "regions": self.regions,
            "grown": self.grown,
            "passed": self.passed,
            "problems": self.problems,
            "symmetries": [s.as_dict() for s in self.symmetries],
        }


def piece_overlap(
    regions: list[np.ndarray], piece_of_point: np.ndarray, n_pieces: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points shared by every region and every piece.

    Parameters
    ----------
    regions : list of (m_i,) int
        Cloud indices (unique within a region).
    piece_of_point : (n,) int
        Piece of every cloud point, ``-1`` for none.
    n_pieces : int

    Returns
    -------
    shared : (R, P) int64
        Points of region ``i`` in piece ``j``.
    region_size : (R,) int64
    piece_size : (P,) int64
    """
    piece_of_point = np.asarray(piece_of_point, dtype=np.int64)
    shared = np.zeros((len(regions), n_pieces), dtype=np.int64)
    sizes = np.zeros(len(regions), dtype=np.int64)
    for i, region in enumerate(regions):
        region = np.asarray(region, dtype=np.int64)
        if region.size and (region.min() < 0 or region.max() >= len(piece_of_point)):
            raise InputError(
                None, f"region {i} indexes points outside the cloud of {len(piece_of_point)}"
            )
        labels = piece_of_point[region]
        shared[i] = np.bincount(labels[labels >= 0], minlength=n_pieces)[:n_pieces]
        sizes[i] = region.size
    pieces = np.bincount(piece_of_point[piece_of_point >= 0], minlength=n_pieces)[:n_pieces]
    return shared, sizes, pieces.astype(np.int64)


def match_pieces(
    shared: np.ndarray, region_size: np.ndarray, piece_size: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One-to-one matching of regions to pieces that maximises the total IoU.

    Parameters
    ----------
    shared : (R, P) int
    region_size : (R,) int
    piece_size : (P,) int

    Returns
    -------
    iou : (P,) float64
        Each piece's IoU with its region, 0 when unmatched (``R < P``, or a
        region sharing nothing with it).
    coverage : (P,) float64
        Each piece's fraction inside its region, 0 when unmatched.
    region : (P,) int64
        The matched region, ``-1`` for none.
    """
    shared = np.asarray(shared, dtype=np.float64)
    n_regions, n_pieces = shared.shape
    union = (
        np.asarray(region_size, dtype=np.float64)[:, None] + np.asarray(piece_size)[None] - shared
    )
    iou_matrix = np.divide(shared, union, out=np.zeros_like(shared), where=union > 0)
    iou, coverage = np.zeros(n_pieces), np.zeros(n_pieces)
    region = np.full(n_pieces, -1, dtype=np.int64)
    if n_regions == 0:
        return iou, coverage, region
    rows, cols = linear_sum_assignment(iou_matrix, maximize=True)
    for i, j in zip(rows, cols, strict=True):
        if shared[i, j] > 0:  # an assignment of nothing to nothing is no match
            iou[j] = iou_matrix[i, j]
            coverage[j] = shared[i, j] / max(1, piece_size[j])
            region[j] = i
    return iou, coverage, region


def _regions(symmetry: Any, grown: bool) -> list[np.ndarray]:
    growth = getattr(symmetry, "growth", None)
    if grown and growth is not None:
        return list(growth.regions)
    return list(symmetry.regions)


def _kind(symmetry: Any) -> str | None:
    """The group of a detected symmetry as :mod:`partsym.detect.groups` names it."""
    group = getattr(symmetry, "group", None)
    return None if group is None else str(group.name)


def names_match(expected: str, detected: str | None) -> bool:
    """Whether a detected group name is the expected one (a scale's factor within 5 %)."""
    if detected is None:
        return False
    if expected.startswith("scale ") and detected.startswith("scale "):
        try:
            want, got = float(expected.split()[1]), float(detected.split()[1].rstrip(","))
        except ValueError:
            return False
        return len(detected.split()) == 2 and abs(got / want - 1) <= 0.05
    return expected == detected


def _score_expected(
    detection: Any, expected: ExpectedSymmetry, criterion: Criterion, piece_of_point, grown: bool
) -> SymmetryScore:
    best: tuple | None = None
    for index, symmetry in enumerate(detection.symmetries):
        regions = _regions(symmetry, grown)
        iou, coverage, region = match_pieces(
            *piece_overlap(regions, piece_of_point, expected.n_pieces)
        )
        passed = criterion.check(len(regions), iou, coverage)
        key = (passed, float(iou.mean()), -abs(len(regions) - expected.n_pieces), -index)
        if best is None or key > best[0]:
            best = (key, index, len(regions), iou, coverage, region, passed)
    if best is None:
        zeros = np.zeros(expected.n_pieces)
        return SymmetryScore(expected.name, expected.kind, expected.n_pieces, 0, None, None,
                             zeros, zeros.copy(), np.full(expected.n_pieces, -1), False)  # fmt: skip
    _, index, found, iou, coverage, region, passed = best
    detected_kind = _kind(detection.symmetries[index])
    name_ok = names_match(expected.kind, detected_kind)
    return SymmetryScore(
        expected.name,
        expected.kind,
        expected.n_pieces,
        found,
        index,
        detected_kind,
        iou,
        coverage,
        region,
        passed and (name_ok or not criterion.name_group),
        name_ok,
    )


def _ordinal(n: int) -> str:
    return f"{n}{'tsnrhtdd'[(n // 10 % 10 != 1) * (n % 10 < 4) * n % 10 :: 4]}"


def _problems(case: KnownCase, scores: list[SymmetryScore], detected: int) -> list[str]:
    """The case-level checks in words: names, ranks, how many were reported."""
    criterion = case.criterion
    problems = []
    for score in scores:
        if score.symmetry is None or not criterion.check(
            score.found, score.iou, score.coverage
        ):
            problems.append(f"{score.name}: not found ({case.criterion.describe(score.expected)})")
            continue
        if criterion.name_group and not score.name_ok:
            problems.append(f"{score.name}: named {score.detected_kind}, not {score.kind}")
        if criterion.ranked_first and score.symmetry >= len(scores):
            problems.append(f"{score.name}: ranked {_ordinal(score.symmetry + 1)}")
    if criterion.at_most is not None and detected > criterion.at_most:
        problems.append(f"{detected} symmetries reported, at most {criterion.at_most}")
    return problems


def _counted(detection: Any) -> int:
    """Symmetries reported, likenesses (ranked last, marked) not counted."""
    return sum(not getattr(s, "likeness", False) for s in detection.symmetries)


def score_detection(detection: Any, case: KnownCase, *, grown: bool = True) -> CaseScore:
    """Score a detection of ``case.shape`` against the case's expected symmetries.

    Parameters
    ----------
    detection : Detection
        Of ``case.shape`` (a mesh input: every point has a source face).
    case : KnownCase
    grown : bool
        Score the grown regions where a symmetry has them (else its seed regions).

    Returns
    -------
    CaseScore

    Raises
    ------
    InputError
        Points without a source face, or faces the case's shape does not have:
        the detection is not of this shape.
    """
    face = np.asarray(detection.cloud.face, dtype=np.int64)
    n_faces = len(case.faces)
    if face.ndim != 1 or not len(face) or face.min() < 0 or face.max() >= n_faces:
        raise InputError(
            case.shape.source,
            f"the detection's points must come from the case's {n_faces} faces "
            "(a detection of this shape, sampled from the mesh)",
        )
    scores = [
        _score_expected(detection, expected, case.criterion, expected.labels[face], grown)
        for expected in case.symmetries
    ]
    detected = len(detection.symmetries)
    problems = _problems(case, scores, _counted(detection))
    if not case.symmetries and _counted(detection):
        problems.append(
            f"{_counted(detection)} symmetries reported on a shape without symmetry"
        )
    return CaseScore(
        case=case.name,
        criterion="; ".join(case.criterion.describe(e.n_pieces) for e in case.symmetries)
        or "no symmetry detected",
        detected=detected,
        regions=[len(_regions(s, grown)) for s in detection.symmetries],
        symmetries=scores,
        grown=grown,
        # a case without symmetry passes when nothing is reported
        passed=not problems,
        problems=problems,
        likenesses=detected - _counted(detection),
    )
