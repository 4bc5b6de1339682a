"""Which tracklet is the ``--target blob`` target, and the frames where that choice is in doubt.

A blob has no known shape, so the choice rests on evidence that a person would
use: the compact-blob score of each hit (:mod:`trackkit.vision.compact`), smooth
motion and a steady area (the tracklet's own score), and **movement**: with the
background taken over the whole video, a target that never moves is invisible,
so a region that stays put through a tracklet is a residue of the background
(saturated flicker, a slow target's ghost, a brick edge that jitters), never the
target (:func:`evidence`).

Where another moving object carries comparable evidence in the same frames (a
second ball rolling by, a head as round as the ball), the tracker cannot know
which one the user meant: :func:`doubtful_frames` names those frames, and the
tracker flags them ``lost`` with a warning to give ``--init`` rather than risk a
wrong ``ok``. So it does where the chosen region sprawls (a person) while compact
blobs show elsewhere (:func:`not_compact`), where the region lies against a much
larger one and may be a piece of it or merged with it (:func:`beside_larger`), and
where it never moves (:func:`still_warning`), and where it only ever sits where a moving
region is at other times (:func:`ghost_of`: the trace a slow part of the path leaves in the
median background).

Examples
--------
>>> class T:  # a tracklet: frames, positions, per-hit fits, score
...     def __init__(self, hits, xs, fit):
...         self.hits, self.xs, self.ys, self.fits = hits, xs, [0.0] * len(hits), [fit] * len(hits)
...     def score(self):
...         return sum(self.fits)
>>> still = T(list(range(10)), [50.0] * 10, 1.0)
>>> moving = T(list(range(10)), [10.0 * k for k in range(10)], 0.5)
>>> evidence(still, 20.0) < evidence(moving, 20.0)
True
"""

from __future__ import annotations

import math
from typing import Protocol

#: A tracklet whose positions span this many of its sizes has fully moved (a ball swinging on a
#: string by half its size has moved a quarter; the target crossing the frame, fully).
MOVED_SIZES = 2.0
#: A rival's evidence at least this fraction of the chosen target's, in the frames they share, puts
#: those frames in doubt (a ball swinging on a string beside a diabolo that scores a third of it).
RIVAL_RATIO = 0.25
#: A rival needs at least this many hits shared with the target.
RIVAL_MIN_HITS = 5
#: A rival is at least this fraction of the target's size (specks beside a fish are no rivals),
#: at least :data:`RIVAL_MIN_PX`, and moved at least half (:func:`moved`).
RIVAL_MIN_SIZE = 0.25
RIVAL_MIN_PX = 8.0


class TrackletLike(Protocol):
    """What the choice reads of a tracklet (:class:`trackkit.vision.track._Tracklet` has it)."""

    hits: list[int]
    fits: list[float]

    def score(self) -> float: ...


def _span_px(xs: list[float], ys: list[float]) -> float:
    return math.hypot(max(xs) - min(xs), max(ys) - min(ys)) if xs else 0.0


def moved(xs: list[float], ys: list[float], size_px: float) -> float:
    """How much a tracklet moved, in [0, 1]: its positions' span over :data:`MOVED_SIZES` of its size.

    Examples
    --------
    >>> moved([0.0, 4.0, 8.0], [0.0, 0.0, 0.0], 40.0), moved([0.0, 90.0], [0.0, 0.0], 40.0)
    (0.1, 1.0)
    """
    return min(1.0, _span_px(xs, ys) / max(MOVED_SIZES * size_px, 1.0))


def evidence(t, size_px: float) -> float:
    """A tracklet's evidence of being the blob target: its score (fit-weighted, smooth, steady area)
    times the square of :func:`moved` (a region that stays put is background residue or a ball
    lying by; a speck that jitters on the spot is not what the user filmed).

    ``t`` has ``score()`` and positions ``xs``, ``ys`` (or ``blobs`` with ``x_px``/``y_px``).
    """
    xs, ys = _positions(t)
    return t.score() * moved(xs, ys, size_px) ** 2


def _positions(t) -> tuple[list[float], list[float]]:
    if hasattr(t, "blobs"):
        return [b.x_px for b in t.blobs], [b.y_px for b in t.blobs]
    return list(t.xs), list(t.ys)


def _lengths(t, size_px: float) -> list[float]:
    return [b.length_px for b in t.blobs] if hasattr(t, "blobs") else [size_px] * len(t.hits)


def doubtful_frames(chain: list, tracks: list, size_px: float) -> tuple[set[int], list[str]]:
    """Frames of the chosen track where another moving object carries comparable evidence.

    A rival is a tracklet outside ``chain`` of at least :data:`RIVAL_MIN_SIZE` of ``size_px`` (and
    :data:`RIVAL_MIN_PX`) that moved at least half, shares at least :data:`RIVAL_MIN_HITS` frames
    with the chain and lies apart from the chain's region in them (further than the sum of the two
    regions' half-lengths, or, without lengths, two sizes); if the sum of
    its fits over the shared frames times how much it moved (:func:`moved`) is at least
    :data:`RIVAL_RATIO` of the same for the chain, every shared frame is in doubt. Returns the
    frames and one line per rival (frames, where it was).

    Examples
    --------
    >>> class T:
    ...     def __init__(self, hits, x0, fit):
    ...         self.hits, self.fits = hits, [fit] * len(hits)
    ...         self.xs, self.ys = [x0 + 5.0 * k for k in hits], [100.0] * len(hits)
    >>> target, ball = T(list(range(20)), 0.0, 0.9), T(list(range(5, 15)), 300.0, 0.8)
    >>> frames, lines = doubtful_frames([target], [target, ball], 20.0)
    >>> sorted(frames) == list(range(5, 15)), len(lines)
    (True, 1)
    >>> doubtful_frames([target], [target, T(list(range(5, 15)), 300.0, 0.1)], 20.0)[0]
    set()
    """
    where: dict[int, tuple[float, float, float, float]] = {}
    all_x: list[float] = []
    all_y: list[float] = []
    for c in chain:
        xs, ys = _positions(c)
        all_x += xs
        all_y += ys
        for k, x, y, f, n in zip(c.hits, xs, ys, c.fits, _lengths(c, 2 * size_px), strict=True):
            where[k] = (x, y, f, n)
    chain_moved = moved(all_x, all_y, size_px)
    doubt: set[int] = set()
    lines: list[str] = []
    for r in tracks:
        if any(r is c for c in chain) or len(r.hits) < RIVAL_MIN_HITS:
            continue
        xs, ys = _positions(r)
        r_size = sorted(_lengths(r, size_px))[len(r.hits) // 2]
        if r_size < max(RIVAL_MIN_SIZE * size_px, RIVAL_MIN_PX) or moved(xs, ys, r_size) < 0.5:
            continue
        shared = [
            (k, f)
            for k, x, y, f, n in zip(r.hits, xs, ys, r.fits, _lengths(r, 2 * size_px), strict=True)
            if k in where and math.hypot(x - where[k][0], y - where[k][1]) > 0.5 * (n + where[k][3])
        ]
        if len(shared) < RIVAL_MIN_HITS:
            continue
        e_rival = sum(f for _, f in shared) * moved(xs, ys, size_px)
        e_chain = sum(where[k][2] for k, _ in shared) * chain_moved
        if e_rival >= RIVAL_RATIO * e_chain:
            ks = [k for k, _ in shared]
            doubt.update(ks)
            i = len(xs) // 2
            lines.append(
                f"another moving blob as target-like as the one tracked (frames {min(ks)}–{max(ks)}, near "
                f"x={xs[i]:.0f}, y={ys[i]:.0f} px): those frames are flagged lost; "
                "give --init X,Y@FRAME to choose the target"
            )
    return doubt, lines


def still_warning(chain: list, size_px: float) -> str | None:
    """A warning when the chosen track never moved by a size (:func:`moved` under 0.5), else None.

    With the background taken over the whole video a target that stays put is invisible, so
    what is left to track is background residue: flicker that saturates, a slow target's
    ghost, clutter that jitters. Its frames are never ``ok``.

    Examples
    --------
    >>> class T:
    ...     hits, fits, xs, ys = [0, 1, 2], [1.0] * 3, [10.0, 12.0, 11.0], [5.0] * 3
    >>> still_warning([T()], 20.0)[:36]
    'the tracked region barely moves (its'
    """
    xs: list[float] = []
    ys: list[float] = []
    for c in chain:
        cx, cy = _positions(c)
        xs += cx
        ys += cy
    if not xs or moved(xs, ys, size_px) >= 0.5:
        return None
    return (
        f"the tracked region barely moves (its positions span {_span_px(xs, ys):.0f} px, under its "
        f"size of {size_px:.0f} px): background residue such as flicker or a ghost, not a target; "
        "every frame flagged lost"
    )


#: The hits of a tracklet at least this compact are its blob-like part (a person scores under 0.1).
PART_FIT = 0.3
#: ... and at least this many of them make a part to judge.
PART_MIN_HITS = 5


def still_part(chain: list, size_px: float) -> tuple[set[int], str | None]:
    """The frames, and a warning, of a chain tracklet whose compact hits (:data:`PART_FIT`) never
    move (:func:`moved` under 0.5) while the tracklet as a whole does; else an empty set and None.

    The tracklet's movement then comes from its other hits (the target merged with a passer-by,
    then a jump onto a ball lying by), and its compact part is background residue, never the
    target: the whole-track test (:func:`still_warning`) sees the movement and passes it. Blob
    seed 8522: a rail target merged with a person in every frame, and a chain that moved from the
    merged region onto a still ball, 9 frames ``ok`` 92-119 px off.

    Examples
    --------
    >>> class T:
    ...     hits = list(range(10))
    ...     fits = [0.1] * 3 + [0.5] * 7
    ...     xs, ys = [0.0, 40.0, 80.0] + [200.0] * 7, [0.0] * 10
    >>> frames, line = still_part([T()], 20.0)
    >>> sorted(frames), line[:34]
    ([3, 4, 5, 6, 7, 8, 9], 'a compact part of the track barely')
    """
    out: set[int] = set()
    for c in chain:
        xs, ys = _positions(c)
        part = [i for i, f in enumerate(c.fits) if f >= PART_FIT]
        if len(part) < PART_MIN_HITS or moved(xs, ys, size_px) < 0.5:
            continue
        if moved([xs[i] for i in part], [ys[i] for i in part], size_px) < 0.5:
            out |= {c.hits[i] for i in part}
    if not out:
        return out, None
    return out, (
        f"a compact part of the track barely moves while the rest of it does ({len(out)} frame(s), "
        "a still ball reached from a merged region?): those frames are flagged lost"
    )


#: A chosen track whose median compact score is under this sprawls (a person, not a ball).
SPRAWL = 0.2
#: A compact detection elsewhere scores at least this.
COMPACT = 0.5


def not_compact(chain: list, tracks: list, size_px: float) -> tuple[set[int], str | None]:
    """All the chain's frames, and a warning, when the chosen track sprawls while compact blobs
    show elsewhere; else an empty set and None.

    The chain sprawls when its median fit (the compact score) is under :data:`SPRAWL`; a compact
    detection is a hit of another tracklet scoring at least :data:`COMPACT`, of at least
    :data:`RIVAL_MIN_PX`, clear of the chain's region in that frame, from a tracklet that moved
    (a quarter, :func:`moved`) or was seen once (a tracklet that stays put is the ghost a slow
    start leaves in the background, or residue). "Clear": outside the chain region's box (or,
    without boxes, further than the two half-lengths). With such detections in at least
    :data:`RIVAL_MIN_HITS` frames (or a fifth of the chain's), the tracker may have followed a
    passer-by instead of a ball it failed to link (an elongated target alone, a fish, is still
    tracked).

    Examples
    --------
    >>> class T:
    ...     def __init__(self, hits, x0, fit):
    ...         self.hits, self.fits = hits, [fit] * len(hits)
    ...         self.xs, self.ys = [x0 + 5.0 * k for k in hits], [100.0] * len(hits)
    >>> person, ball = T(list(range(20)), 0.0, 0.05), T([3], 300.0, 0.95)
    >>> frames, line = not_compact([person], [person] + [T([k], 300.0, 0.95) for k in range(6)], 20.0)
    >>> len(frames), line is not None
    (20, True)
    >>> not_compact([person], [person, ball], 20.0)[1] is None
    True
    """
    fits = sorted(f for c in chain for f in c.fits)
    if not fits or fits[len(fits) // 2] >= SPRAWL:
        return set(), None
    where: dict[int, tuple[float, float, float]] = {}
    boxes: dict[int, tuple] = {}
    for c in chain:
        xs, ys = _positions(c)
        for k, x, y, n in zip(c.hits, xs, ys, _lengths(c, size_px), strict=True):
            where[k] = (x, y, n)
        for k, b in zip(c.hits, getattr(c, "blobs", ()), strict=False):
            boxes[k] = b.bbox
    seen: set[int] = set()
    for r in tracks:
        if any(r is c for c in chain):
            continue
        xs, ys = _positions(r)
        lengths = _lengths(r, size_px)
        if len(r.hits) > 1 and moved(xs, ys, sorted(lengths)[len(lengths) // 2]) < 0.25:
            continue
        for k, x, y, f, n in zip(r.hits, xs, ys, r.fits, lengths, strict=True):
            if f < COMPACT or n < RIVAL_MIN_PX:
                continue
            w, box = where.get(k), boxes.get(k)
            if box is not None:
                clear = not (box[0] <= x < box[2] and box[1] <= y < box[3])
            else:
                clear = w is None or math.hypot(x - w[0], y - w[1]) > 0.5 * (n + w[2])
            if clear:
                seen.add(k)
    if len(seen) < min(RIVAL_MIN_HITS, max(1, len(where) // 5)):
        return set(), None
    return set(where), (
        f"the tracked region sprawls (median compact score {fits[len(fits) // 2]:.2f}) while compact "
        f"blobs show elsewhere in {len(seen)} frame(s): it may be a passer-by, not the target; every "
        "frame flagged lost: give --init X,Y@FRAME to choose the target"
    )


def beside_larger(chain: list, regions: dict) -> tuple[set[int], str | None]:
    """Frames where the chosen region lies against a region at least 3 times its area (a piece of
    it, or the target merging into a person walking behind), and a warning; else an empty set, None.

    ``regions``: per frame the detected regions (``x_px``, ``y_px``, ``area_px``, ``bbox``).
    "Against": the boxes are closer than a quarter of the chosen region's length (3 px at least).

    Examples
    --------
    >>> from types import SimpleNamespace as NS
    >>> b = NS(x_px=50.0, y_px=50.0, area_px=300.0, length_px=20.0, bbox=(40, 40, 60, 60))
    >>> big = NS(x_px=80.0, y_px=50.0, area_px=2000.0, bbox=(62, 20, 110, 90))
    >>> chain = [NS(hits=[4], blobs=[b])]
    >>> beside_larger(chain, {4: [big]})[0]
    {4}
    >>> beside_larger(chain, {4: [NS(x_px=200.0, y_px=50.0, area_px=2000.0, bbox=(180, 20, 230, 90))]})[0]
    set()
    """
    out: set[int] = set()
    for c in chain:
        for k, b in zip(c.hits, c.blobs, strict=True):
            gap_max = max(3.0, 0.25 * b.length_px)
            for r in regions.get(k, ()):
                if (
                    r.area_px < 3.0 * b.area_px
                    or math.hypot(r.x_px - b.x_px, r.y_px - b.y_px) < 0.5 * b.length_px
                ):
                    continue
                gx = max(r.bbox[0] - b.bbox[2], b.bbox[0] - r.bbox[2], 0)
                gy = max(r.bbox[1] - b.bbox[3], b.bbox[1] - r.bbox[3], 0)
                if math.hypot(gx, gy) < gap_max:
                    out.add(k)
                    break
    if not out:
        return out, None
    return out, (
        f"in {len(out)} frame(s) the target lies against a much larger region (a piece of it, or merged "
        "with something passing behind): those frames are flagged lost"
    )


def ghost_of(chain: list, tracks: list, size_px: float) -> str | None:
    """A warning when the chosen track is the ghost of another, moving one; else None.

    With a median background, where the target lingers (a slow start or end of its path) the
    background holds it, and the frame minus the background shows its trace there while it is
    elsewhere. The chain is taken for such a ghost when another tracklet that moved (half,
    :func:`moved`), is not sprawling (median fit :data:`SPRAWL` or more) and is at most 4 times
    the chain's size shares at least 3 frames with it, apart from it, and in at least half of the
    chain's hits the chain sits within half that tracklet's size of where that tracklet is at
    another frame (3 or more frames away). A fish's own ghost (it rests, then flees) is no
    rival: it does not move.

    Examples
    --------
    >>> class T:
    ...     def __init__(self, hits, xs, fit=0.9):
    ...         self.hits, self.fits, self.xs, self.ys = hits, [fit] * len(hits), xs, [50.0] * len(hits)
    >>> target = T(list(range(20)), [100.0 - 4.0 * k for k in range(20)])  # leaves x=100 at frame 0
    >>> trace = T(list(range(5, 20)), [99.0] * 15)  # sits where the target was at frame 0
    >>> ghost_of([trace], [trace, target], 20.0)[:30]
    'the tracked region only ever s'
    >>> ghost_of([target], [trace, target], 20.0) is None
    True
    """
    hits: list[tuple[int, float, float]] = []
    for c in chain:
        xs, ys = _positions(c)
        hits += list(zip(c.hits, xs, ys, strict=True))
    if not hits:
        return None
    at = {k: (x, y) for k, x, y in hits}
    for r in tracks:
        if any(r is c for c in chain) or len(r.hits) < 3:
            continue
        xs, ys = _positions(r)
        lengths = _lengths(r, size_px)
        r_size = sorted(lengths)[len(lengths) // 2]
        fits = sorted(r.fits)
        if moved(xs, ys, r_size) < 0.5 or fits[len(fits) // 2] < SPRAWL or r_size > 4.0 * size_px:
            continue  # a ghost is the trace of a target-like thing of about its size, not of a person
        apart = [
            k
            for k, x, y in zip(r.hits, xs, ys, strict=True)
            if k in at and math.hypot(x - at[k][0], y - at[k][1]) > 0.5 * (r_size + size_px)
        ]
        if len(apart) < 3:
            continue
        traced = sum(
            any(
                abs(j - k) >= 3 and math.hypot(x - xj, y - yj) <= 0.5 * r_size
                for j, xj, yj in zip(r.hits, xs, ys, strict=True)
            )
            for k, x, y in hits
        )
        if traced >= 0.5 * len(hits):
            i = len(xs) // 2
            return (
                f"the tracked region only ever sits where another, moving region (near x={xs[i]:.0f}, "
                f"y={ys[i]:.0f} px) is at other times: the ghost a slow part of its path leaves in the "
                "background; every frame flagged lost: give --init X,Y@FRAME on the target"
            )
    return None


def doubts(
    chain: list, tracks: list, regions: dict, *, user_chose: bool = False
) -> tuple[set[int], list[str]]:
    """Every rule of this module on the chosen track: the frames never to flag ``ok``, and the
    warnings (one line each).

    ``user_chose`` (``--init``): the user's click picked the target, so only the measurement
    rule (:func:`beside_larger`) applies; otherwise also :func:`doubtful_frames`,
    :func:`still_warning`, :func:`not_compact`, :func:`still_part` and :func:`ghost_of`.

    Examples
    --------
    >>> from types import SimpleNamespace as NS
    >>> b = [NS(x_px=10.0 * k, y_px=50.0, area_px=300.0, length_px=20.0, bbox=(0, 0, 1, 1)) for k in range(9)]
    >>> ball = NS(hits=list(range(9)), blobs=b, fits=[0.9] * 9)
    >>> doubts([ball], [ball], {})
    (set(), [])
    """
    sizes = sorted(b.length_px for c in chain for b in c.blobs)
    size = sizes[len(sizes) // 2] if sizes else 0.0
    out: set[int] = set()
    lines: list[str] = []
    everything = {k for c in chain for k in c.hits}
    if not user_chose:
        frames, rivals = doubtful_frames(chain, tracks, size)
        out |= frames
        lines += rivals
        for line in (still_warning(chain, size), ghost_of(chain, tracks, size)):
            if line:  # background residue, or a moving target's trace: not the target
                out |= everything
                lines.append(line)
        for rule in (not_compact(chain, tracks, size), still_part(chain, size)):
            frames, line = rule
            if line:
                out |= frames
                lines.append(line)
    frames, line = beside_larger(chain, regions)
    if line:
        out |= frames
        lines.append(line)
    return out, lines
