"""Flight order of line pieces: sweep blocks of pieces boustrophedon, blocks nearest-first.

A block is a run of pieces on consecutive lines, one per line, each facing the next (like the
cells of a boustrophedon decomposition, which split where the field splits around a hole or a
concave bay). Sweeping one block before the next means no line is flown back and forth piece by
piece across a gap.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .lines import FloatArray
from .pieces import Pieces

__all__ = ["Block", "Visit", "blocks_of", "order_blocks", "paper_order"]


@dataclass(frozen=True)
class Visit:
    """Fly piece ``index``; ``forward`` means from ``t0`` to ``t1``."""

    index: int
    forward: bool


@dataclass(frozen=True)
class Block:
    """Piece indices on consecutive lines, first line first."""

    pieces: tuple[int, ...]


def blocks_of(pieces: Pieces, reach_m: float) -> list[Block]:
    """Group pieces into blocks swept one after the other.

    Pieces on neighbouring lines face each other when their intervals, each widened by
    ``reach_m`` at both ends, overlap. A block runs on from piece ``a`` to piece ``b`` on the
    next line when each is the other's best partner (longest overlap): at a split the block
    follows the main branch and the side branch becomes a block of its own, so small bays and
    hole edges do not chop the field into many short blocks.

    Examples
    --------
    >>> from .lines import LineFamily
    >>> fam = LineFamily(0.0, 16.0, 4, 4.0)
    >>> p = Pieces(np.array([0, 1, 1, 2, 3]), np.array([0.0, 0.0, 6.0, 0.0, 0.0]),
    ...            np.array([9.0, 4.0, 9.0, 9.0, 9.0]), fam)
    >>> [b.pieces for b in blocks_of(p, 0.5)]
    [(0, 1, 3, 4), (2,)]
    """
    lines = pieces.line.tolist()
    lo = (pieces.t0 - reach_m).tolist()
    hi = (pieces.t1 + reach_m).tolist()
    by_line: dict[int, list[int]] = {}
    for i, k in enumerate(lines):
        by_line.setdefault(k, []).append(i)
    best_succ: dict[int, tuple[float, int]] = {}
    best_pred: dict[int, tuple[float, int]] = {}
    for k, members in by_line.items():
        for j in by_line.get(k + 1, []):
            for i in members:
                overlap = min(hi[i], hi[j]) - max(lo[i], lo[j])
                if overlap <= 0.0:
                    continue
                if overlap > best_succ.get(i, (0.0, -1))[0]:
                    best_succ[i] = (overlap, j)
                if overlap > best_pred.get(j, (0.0, -1))[0]:
                    best_pred[j] = (overlap, i)
    block_of: dict[int, int] = {}
    runs: list[list[int]] = []
    for i in range(len(lines)):
        before = best_pred.get(i, (0.0, -1))[1]
        if before >= 0 and best_succ[before][1] == i:
            b = block_of[before]
            runs[b].append(i)
            block_of[i] = b
        else:
            block_of[i] = len(runs)
            runs.append([i])
    return [Block(tuple(r)) for r in runs]


def _sweep(block: Block, from_first: bool, start_forward: bool) -> list[Visit]:
    seq = block.pieces if from_first else block.pieces[::-1]
    return [Visit(i, start_forward == (n % 2 == 0)) for n, i in enumerate(seq)]


# A block can be entered at four corners: (from its first line?, flying forward?). Corner c's
# point is the entry of option c; the sweep then leaves at another corner, exit_corner[c].
_OPTIONS = ((True, True), (True, False), (False, True), (False, False))


def _corners(pieces: Pieces, blocks: list[Block]) -> tuple[FloatArray, npt.NDArray[np.intp]]:
    q, t0, t1 = pieces.q, pieces.t0, pieces.t1
    points = np.empty((len(blocks), 4, 2), dtype=np.float64)
    exits = np.empty((len(blocks), 4), dtype=np.intp)
    for b, block in enumerate(blocks):
        for c, (from_first, fwd) in enumerate(_OPTIONS):
            i = block.pieces[0] if from_first else block.pieces[-1]
            points[b, c] = (t0[i] if fwd else t1[i], q[i])
            last = _sweep(block, from_first, fwd)[-1]
            # The sweep ends on the block's other end line, at t1 when flown forward.
            exits[b, c] = (2 if from_first else 0) + (1 if last.forward else 0)
    return points, exits


def _dist(d: FloatArray) -> FloatArray:
    """Length of each 2-vector along the last axis (``np.linalg.norm`` costs more per call)."""
    return np.hypot(d[..., 0], d[..., 1])


def _two_opt(
    seq: list[tuple[int, int]], points: FloatArray, exits: npt.NDArray[np.intp]
) -> list[tuple[int, int]]:
    """Improve a block sequence (first entry fixed) by 2-opt moves and corner changes.

    Reversing a run of blocks and sweeping each of them backwards (enter at its old exit)
    keeps the sweeps' own lengths, so a move only changes the two hops at the run's ends.
    """
    seq = list(seq)
    for _ in range(4 * len(seq) + 8):
        improved = False
        n = len(seq)
        entry = np.array([points[b, c] for b, c in seq])
        leave = np.array([points[b, exits[b, c]] for b, c in seq])
        if n >= 3:
            i = np.arange(1, n)[:, None]
            j = np.arange(1, n)[None, :]
            prev_exit = leave[i - 1]
            old = _dist(prev_exit - entry[i])
            new = _dist(prev_exit - leave[j])
            tail = np.minimum(j + 1, n - 1)
            has_tail = j < n - 1
            old = old + np.where(has_tail, _dist(leave[j] - entry[tail]), 0.0)
            new = new + np.where(has_tail, _dist(entry[i] - entry[tail]), 0.0)
            gain = np.where(j >= i, old - new, 0.0)
            best = int(np.argmax(gain))
            if gain.flat[best] > 1e-6:
                a, b = divmod(best, n - 1)
                a, b = a + 1, b + 1
                run = [(blk, int(exits[blk, c])) for blk, c in reversed(seq[a : b + 1])]
                seq[a : b + 1] = run
                improved = True
        for k in range(1, len(seq)):
            blk, c = seq[k]
            before = points[seq[k - 1][0], exits[seq[k - 1][0], seq[k - 1][1]]]
            cost = _dist(points[blk] - before)
            if k + 1 < len(seq):
                nxt = points[seq[k + 1][0], seq[k + 1][1]]
                cost = cost + _dist(points[blk, exits[blk]] - nxt)
            choice = int(np.argmin(cost))
            if cost[choice] < cost[c] - 1e-6:
                seq[k] = (blk, choice)
                improved = True
        if not improved:
            break
    return seq


def _split_at_start(
    pieces: Pieces, blocks: list[Block], start_tq: tuple[float, float]
) -> tuple[list[Block], int, int]:
    """Blocks with the one holding the nearest line end split there; (blocks, block, corner)."""
    sx, sy = start_tq
    q = pieces.q
    d0 = np.hypot(pieces.t0 - sx, q - sy)
    d1 = np.hypot(pieces.t1 - sx, q - sy)
    i = int(np.argmin(np.minimum(d0, d1)))
    forward = bool(d0[i] <= d1[i])
    b = next(n for n, block in enumerate(blocks) if i in block.pieces)
    run = blocks[b].pieces
    j = run.index(i)
    if j == 0:
        return blocks, b, 0 if forward else 1
    if j == len(run) - 1:
        return blocks, b, 2 if forward else 3
    # Sweep towards the nearer end of the block; the other part waits as its own block.
    before, after = Block(run[:j]), Block(run[j:])
    if len(before.pieces) < len(after.pieces):
        before, after = Block(run[: j + 1]), Block(run[j + 1 :])
        out = [*blocks[:b], before, after, *blocks[b + 1 :]]
        return out, b, 2 if forward else 3
    out = [*blocks[:b], before, after, *blocks[b + 1 :]]
    return out, b + 1, 0 if forward else 1


def order_blocks(
    pieces: Pieces, blocks: list[Block], start_tq: tuple[float, float] | None
) -> list[Visit]:
    """Sweep every block, starting at the line end nearest ``start_tq``.

    If that end is in the middle of a block, the block is split there: the sweep goes from the
    start to one end of the block and the rest becomes a block of its own. The block order is
    built nearest corner first and then shortened by 2-opt moves and corner changes
    (straight-line hop lengths). Without a start the plan begins at the first piece of the
    first line, flown forward. A block's corners are the ends of its first and last piece.

    Examples
    --------
    >>> from .lines import LineFamily
    >>> p = Pieces(np.array([0, 1, 2]), np.zeros(3), np.full(3, 10.0), LineFamily(0, 12, 3, 4.0))
    >>> [(v.index, v.forward) for v in order_blocks(p, blocks_of(p, 4.0), (11.0, 6.0))]
    [(1, False), (0, True), (2, False)]
    """
    b, c = 0, 0
    if start_tq is not None:
        blocks, b, c = _split_at_start(pieces, blocks, start_tq)
    points, exits = _corners(pieces, blocks)
    remaining = np.ones(len(blocks), dtype=bool)
    seq: list[tuple[int, int]] = []
    while True:
        seq.append((b, c))
        remaining[b] = False
        if not remaining.any():
            break
        d = np.linalg.norm(points - points[b, exits[b, c]], axis=2)
        d[~remaining] = math.inf
        b, c = divmod(int(np.argmin(d)), 4)
    seq = _two_opt(seq, points, exits)
    visits: list[Visit] = []
    for b, c in seq:
        visits.extend(_sweep(blocks[b], *_OPTIONS[c]))
    return visits


def paper_order(pieces: Pieces, start_tq: tuple[float, float] | None) -> list[Visit]:
    """The paper's order: line after line, alternating direction, every crossing pair in turn.

    The sequence starts from whichever of its four extreme ends (first or last line, either
    end) lies nearest the UAV; without a position, from the first line's low end.

    Examples
    --------
    >>> from .lines import LineFamily
    >>> p = Pieces(np.array([0, 1, 1]), np.zeros(3) + [0, 0, 6], np.array([9.0, 4.0, 9.0]),
    ...            LineFamily(0, 8, 2, 4.0))
    >>> [(v.index, v.forward) for v in paper_order(p, None)]
    [(0, True), (2, False), (1, False)]
    """
    lines = sorted(set(pieces.line.tolist()))
    by_line: dict[int, list[int]] = {k: [] for k in lines}
    for i, k in enumerate(pieces.line.tolist()):
        by_line[k].append(i)
    q = pieces.q

    def sequence(reverse_lines: bool, first_forward: bool) -> list[Visit]:
        out: list[Visit] = []
        for n, k in enumerate(lines[::-1] if reverse_lines else lines):
            fwd = first_forward == (n % 2 == 0)
            members = by_line[k] if fwd else by_line[k][::-1]
            out.extend(Visit(i, fwd) for i in members)
        return out

    candidates = [sequence(r, f) for r in (False, True) for f in (True, False)]
    if start_tq is None:
        return candidates[0]

    def entry(seq: list[Visit]) -> FloatArray:
        v = seq[0]
        return np.array((pieces.t0[v.index] if v.forward else pieces.t1[v.index], q[v.index]))

    dists = [float(np.linalg.norm(entry(s) - np.asarray(start_tq))) for s in candidates]
    return candidates[int(np.argmin(dists))]
