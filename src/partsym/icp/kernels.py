"""Compiled kernels behind :mod:`partsym.icp` (private).

Everything here works on *prepared* clouds (see :class:`partsym.icp.PreparedCloud`):
float64 points in the leaf order of their k-d tree, a nearest-neighbour
candidate table on a grid around them, and index arrays in that order. The
public module validates, samples and keeps the books; these functions only
compute, and all of them release the GIL so that pairs can run on threads.

Why hand-written nearest neighbours: one ICP iteration asks for 512 nearest
neighbours in a 512-point cloud, and a distance costs tens of those
iterations. From Python, :class:`scipy.spatial.cKDTree` costs about 1 µs a
query and a brute-force 512×512 block (NumPy or torch) more; inside one
compiled loop, a lookup in a precomputed candidate list costs about 60 ns.
The hot loops are written out in one function on purpose: passing tuples of
arrays to a helper per query cost more than the query itself (measured,
numba 0.68). ``docs/icp.md`` has the figures.
"""

from __future__ import annotations

import numpy as np
from numba import njit

LEAF_SIZE = 8


STACK_DEPTH = 64  # far more than the depth of a tree over a few thousand points


TABLE_BLOCK = 3  # cells per block edge in build_cell_table (see there)


RIVALS = 4  # points nearest to a cell's centre that prune its candidate list


TIE = 1e-10  # sigma_3 / sigma_1 below which orthogonal_factor prefers the rotation


def build_kdtree(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, ...]]:
    """Build a k-d tree with bounding boxes over a small cloud.

    Parameters
    ----------
    points : (n, 3) float

    Returns
    -------
    ordered : (n, 3) float64
        ``points[order]``: the points in leaf order.
    order : (n,) int64
        Row of ``points`` that each row of ``ordered`` came from.
    tree : tuple of six arrays
        ``(box_lo (m, 3), box_hi (m, 3), left (m,), right (m,), start (m,), stop (m,))``;
        node 0 is the root; ``left == -1`` marks a leaf covering
        ``ordered[start:stop]``.
    """
    points = np.asarray(points, dtype=np.float64)
    order = np.arange(len(points), dtype=np.int64)
    box_lo: list[np.ndarray] = []
    box_hi: list[np.ndarray] = []
    left: list[int] = []
    right: list[int] = []
    start: list[int] = []
    stop: list[int] = []

    def split(begin: int, end: int) -> int:
        node = len(left)
        members = points[order[begin:end]]
        box_lo.append(members.min(axis=0))
        box_hi.append(members.max(axis=0))
        left.append(-1)
        right.append(-1)
        start.append(begin)
        stop.append(end)
        if end - begin > LEAF_SIZE:
            axis = int(np.argmax(box_hi[node] - box_lo[node]))
            by_axis = np.argsort(members[:, axis], kind="stable")
            order[begin:end] = order[begin:end][by_axis]
            middle = (begin + end) // 2
            left[node] = split(begin, middle)
            right[node] = split(middle, end)
        return node

    split(0, len(points))
    tree = (
        np.array(box_lo),
        np.array(box_hi),
        np.array(left, dtype=np.int64),
        np.array(right, dtype=np.int64),
        np.array(start, dtype=np.int64),
        np.array(stop, dtype=np.int64),
    )
    return np.ascontiguousarray(points[order]), order, tree


@njit(cache=True, nogil=True)
def tree_nearest(qx, qy, qz, points, box_lo, box_hi, left, right, start, stop, stack, stack_dist):
    """Exact nearest neighbour by k-d tree search (the fallback outside the table).

    Returns ``(row of points, squared distance)``. ``stack`` (int64) and
    ``stack_dist`` (float64) are caller-owned scratch of length ``STACK_DEPTH``.
    """
    best = np.inf
    best_index = -1
    stack[0] = 0
    stack_dist[0] = 0.0
    top = 1
    while top > 0:
        top -= 1
        node = stack[top]
        if stack_dist[top] >= best:
            continue
        child = left[node]
        if child < 0:
            for p in range(start[node], stop[node]):
                dx = points[p, 0] - qx
                dy = points[p, 1] - qy
                dz = points[p, 2] - qz
                d2 = dx * dx + dy * dy + dz * dz
                if d2 < best:
                    best = d2
                    best_index = p
            continue
        other = right[node]
        gap_child = 0.0
        gap_other = 0.0
        for axis in range(3):
            q = qx if axis == 0 else (qy if axis == 1 else qz)
            if q < box_lo[child, axis]:
                gap_child += (box_lo[child, axis] - q) ** 2
            elif q > box_hi[child, axis]:
                gap_child += (q - box_hi[child, axis]) ** 2
            if q < box_lo[other, axis]:
                gap_other += (box_lo[other, axis] - q) ** 2
            elif q > box_hi[other, axis]:
                gap_other += (q - box_hi[other, axis]) ** 2
        # push the farther child first so that the nearer one is searched first
        if gap_child < gap_other:
            first, first_gap, second, second_gap = other, gap_other, child, gap_child
        else:
            first, first_gap, second, second_gap = child, gap_child, other, gap_other
        if first_gap < best:
            stack[top] = first
            stack_dist[top] = first_gap
            top += 1
        if second_gap < best:
            stack[top] = second
            stack_dist[top] = second_gap
            top += 1
    return best_index, best


@njit(cache=True, nogil=True, fastmath=True)
def build_cell_table(points, cell_size, band):
    """Nearest-neighbour candidate lists on a grid around a cloud.

    Every grid cell within ``band`` cells of an occupied cell gets the list of
    all points that can be the nearest neighbour of *some* query inside it:
    with ``c`` the cell centre, ``r`` its half-diagonal and ``p_c`` the point
    nearest to ``c``, the nearest point ``p*`` of any query ``q`` in the cell has
    ``|c - p*| <= |q - p*| + r <= |q - p_c| + r <= |c - p_c| + 2r``. So the points
    within ``|c - p_c| + 2r`` of ``c`` contain the exact answer, and a query
    scans a dozen candidates instead of descending a tree.

    Parameters
    ----------
    points : (n, 3) float64
    cell_size : float
    band : int
        Cells farther than this (Chebyshev, in cells) from every occupied cell
        get no list; queries there use the tree.

    Returns
    -------
    frame : (4,) float64
        Grid origin x, y, z and ``1 / cell_size``.
    dims : (3,) int64
        Cells along x, y, z.
    cell_start : (cells + 1,) int32
        Candidates of flat cell ``(ix * ny + iy) * nz + iz`` are
        ``candidates[cell_start[cell]:cell_start[cell + 1]]`` (empty off the band).
    candidates : (total,) int32
        Rows of ``points``.
    """
    n = points.shape[0]
    xs = np.ascontiguousarray(points[:, 0])
    ys = np.ascontiguousarray(points[:, 1])
    zs = np.ascontiguousarray(points[:, 2])
    lo = np.empty(3)
    dims = np.empty(3, np.int64)
    for axis in range(3):
        low = points[:, axis].min() - band * cell_size
        high = points[:, axis].max() + band * cell_size
        lo[axis] = low
        dims[axis] = max(int(np.ceil((high - low) / cell_size)), 1)
    nx, ny, nz = dims[0], dims[1], dims[2]
    mask = np.zeros((nx, ny, nz), np.bool_)
    for p in range(n):
        ix = min(int((xs[p] - lo[0]) / cell_size), nx - 1)
        iy = min(int((ys[p] - lo[1]) / cell_size), ny - 1)
        iz = min(int((zs[p] - lo[2]) / cell_size), nz - 1)
        mask[ix, iy, iz] = True
    # dilate the occupied cells by `band` along each axis in turn (a box filter)
    for axis in range(3):
        grown = np.zeros((nx, ny, nz), np.bool_)
        for ix in range(nx):
            for iy in range(ny):
                for iz in range(nz):
                    if not mask[ix, iy, iz]:
                        continue
                    if axis == 0:
                        for k in range(max(ix - band, 0), min(ix + band, nx - 1) + 1):
                            grown[k, iy, iz] = True
                    elif axis == 1:
                        for k in range(max(iy - band, 0), min(iy + band, ny - 1) + 1):
                            grown[ix, k, iz] = True
                    else:
                        for k in range(max(iz - band, 0), min(iz + band, nz - 1) + 1):
                            grown[ix, iy, k] = True
        mask = grown
    # Cells are handled in blocks of TABLE_BLOCK^3: one scan of all points per block
    # keeps the points that can matter to any of its cells, and each cell scans
    # only those (the scan of every point per cell was most of prepare's time).
    # With b the block centre and R its half-diagonal, a cell c of the block has
    # |c - b| <= R, so its nearest distance d_c <= d_b + R, and each of its
    # candidates p (|p - c| <= d_c + reach) has |p - b| <= d_b + 2R + reach.
    n_cells = nx * ny * nz
    cell_start = np.zeros(n_cells + 1, np.int32)
    counts = np.zeros(n_cells, np.int64)
    block = TABLE_BLOCK
    reach = np.sqrt(3.0) * cell_size  # twice the half-diagonal
    block_half = 0.5 * np.sqrt(3.0) * block * cell_size
    kept = np.empty(n, np.int64)
    dist2 = np.empty(n)
    rivals = np.empty(RIVALS, np.int64)  # rows of `kept` nearest to the cell centre
    total = 0
    lists = np.empty(max(16 * n, 64), np.int32)
    list_start = np.full(n_cells, -1, np.int64)
    for bx in range(0, nx, block):
        for by in range(0, ny, block):
            for bz in range(0, nz, block):
                ex, ey, ez = min(bx + block, nx), min(by + block, ny), min(bz + block, nz)
                occupied = False
                for ix in range(bx, ex):
                    for iy in range(by, ey):
                        for iz in range(bz, ez):
                            if mask[ix, iy, iz]:
                                occupied = True
                if not occupied:
                    continue
                cx = lo[0] + 0.5 * (bx + ex) * cell_size
                cy = lo[1] + 0.5 * (by + ey) * cell_size
                cz = lo[2] + 0.5 * (bz + ez) * cell_size
                nearest2 = np.inf
                for p in range(n):
                    d2 = (xs[p] - cx) ** 2 + (ys[p] - cy) ** 2 + (zs[p] - cz) ** 2
                    dist2[p] = d2
                    nearest2 = min(nearest2, d2)
                bound = (np.sqrt(nearest2) + 2.0 * block_half + reach) ** 2 * (1.0 + 1e-6)
                n_kept = 0
                for p in range(n):  # ascending, so each cell's list is too
                    if dist2[p] <= bound:
                        kept[n_kept] = p
                        n_kept += 1
                for ix in range(bx, ex):
                    for iy in range(by, ey):
                        for iz in range(bz, ez):
                            if not mask[ix, iy, iz]:
                                continue
                            qx = lo[0] + (ix + 0.5) * cell_size
                            qy = lo[1] + (iy + 0.5) * cell_size
                            qz = lo[2] + (iz + 0.5) * cell_size
                            cell_nearest2 = np.inf
                            for k in range(n_kept):
                                p = kept[k]
                                d2 = (xs[p] - qx) ** 2 + (ys[p] - qy) ** 2 + (zs[p] - qz) ** 2
                                dist2[k] = d2
                                cell_nearest2 = min(cell_nearest2, d2)
                            # a relative slack keeps rounding from dropping the true answer
                            limit = (np.sqrt(cell_nearest2) + reach) ** 2 * (1.0 + 1e-9)
                            # The RIVALS points nearest to the centre, sorted, sought among
                            # those within the limit only: a point beyond it is farther
                            # from the centre than every listed p, so it is not nearer
                            # than p all over the cell and could prune nothing.
                            n_rivals = 0
                            for k in range(n_kept):
                                d2 = dist2[k]
                                if d2 > limit:
                                    continue
                                slot = n_rivals
                                while slot > 0 and d2 < dist2[rivals[slot - 1]]:
                                    if slot < RIVALS:
                                        rivals[slot] = rivals[slot - 1]
                                    slot -= 1
                                if slot < RIVALS:
                                    rivals[slot] = k
                                    n_rivals = min(n_rivals + 1, RIVALS)
                            if total + n_kept > lists.shape[0]:
                                grown_lists = np.empty(2 * (total + n_kept), np.int32)
                                grown_lists[:total] = lists[:total]
                                lists = grown_lists
                            cell = (ix * ny + iy) * nz + iz
                            list_start[cell] = total
                            count = 0
                            for k in range(n_kept):
                                if dist2[k] > limit:
                                    continue
                                # Drop p if some rival r is nearer than p everywhere in the
                                # cell: |q - p|^2 - |q - r|^2 is linear in q, and its minimum
                                # over the cell is its value at the centre minus
                                # cell_size * sum_i |p_i - r_i|. If p is the nearest point
                                # of some q in the cell that minimum is <= 0 for every r,
                                # so the exact answer is never dropped.
                                p = kept[k]
                                possible = True
                                for m in range(n_rivals):
                                    r = kept[rivals[m]]
                                    if r == p:
                                        continue
                                    spread = (abs(xs[p] - xs[r]) + abs(ys[p] - ys[r])
                                              + abs(zs[p] - zs[r]))  # fmt: skip
                                    gap = dist2[k] - dist2[rivals[m]] - cell_size * spread
                                    if gap > 1e-9 * (1.0 + dist2[k]):
                                        possible = False
                                        break
                                if possible:
                                    lists[total + count] = p
                                    count += 1
                            counts[cell] = count
                            total += count
    # lay the lists out in flat cell order
    running = 0
    for cell in range(n_cells):
        running += counts[cell]
        cell_start[cell + 1] = running
    candidates = np.empty(running, np.int32)
    for cell in range(n_cells):
        if counts[cell]:
            source = list_start[cell]
            candidates[cell_start[cell] : cell_start[cell + 1]] = lists[source : source + counts[cell]]
    frame = np.array([lo[0], lo[1], lo[2], 1.0 / cell_size])
    return frame, dims, cell_start, candidates


@njit(cache=True, nogil=True)
def orthogonal_factor(matrix):
    """The orthogonal matrix nearest to a 3×3 matrix: ``U @ Vt`` of its SVD.

    This is orthogonal Procrustes *without* determinant correction (reflections
    allowed). Computed by scaled Newton iteration on the polar decomposition,
    ``X <- (g X + X^-T / g) / 2`` with Higham's Frobenius scaling ``g``, which
    converges quadratically to ``U @ Vt`` for a nonsingular matrix in a handful
    of steps of scalar 3×3 algebra; LAPACK's SVD through numba costs ~5 µs a
    call, more than a coarse ICP pass's queries. A (nearly) singular matrix,
    whose factor is not unique (a flat patch's cross-covariance), goes to the SVD;
    for an (up to rounding) rank-2 matrix the rotation is returned of the two
    equally good factors.

    Parameters
    ----------
    matrix : (3, 3) float64

    Returns
    -------
    (3, 3) float64
        Orthogonal.
    """
    x = matrix.copy()
    norm2 = 0.0
    for i in range(3):
        for j in range(3):
            norm2 += x[i, j] * x[i, j]
    inverse_t = np.empty((3, 3))
    converged = False
    for _ in range(30):
        # cofactors: X^-T = cofactor(X) / det(X)
        c00 = x[1, 1] * x[2, 2] - x[1, 2] * x[2, 1]
        c01 = x[1, 2] * x[2, 0] - x[1, 0] * x[2, 2]
        c02 = x[1, 0] * x[2, 1] - x[1, 1] * x[2, 0]
        det = x[0, 0] * c00 + x[0, 1] * c01 + x[0, 2] * c02
        size2 = 0.0
        for i in range(3):
            for j in range(3):
                size2 += x[i, j] * x[i, j]
        # relative to |X|^3: the smallest singular value is below ~1e-7 of the largest
        if not (abs(det) > 1e-7 * size2 * np.sqrt(size2)):
            break
        inverse_t[0, 0] = c00 / det
        inverse_t[0, 1] = c01 / det
        inverse_t[0, 2] = c02 / det
        inverse_t[1, 0] = (x[0, 2] * x[2, 1] - x[0, 1] * x[2, 2]) / det
        inverse_t[1, 1] = (x[0, 0] * x[2, 2] - x[0, 2] * x[2, 0]) / det
        inverse_t[1, 2] = (x[0, 1] * x[2, 0] - x[0, 0] * x[2, 1]) / det
        inverse_t[2, 0] = (x[0, 1] * x[1, 2] - x[0, 2] * x[1, 1]) / det
        inverse_t[2, 1] = (x[0, 2] * x[1, 0] - x[0, 0] * x[1, 2]) / det
        inverse_t[2, 2] = (x[0, 0] * x[1, 1] - x[0, 1] * x[1, 0]) / det
        inverse2 = 0.0
        for i in range(3):
            for j in range(3):
                inverse2 += inverse_t[i, j] * inverse_t[i, j]
        gamma = np.sqrt(np.sqrt(inverse2 / size2))
        change = 0.0
        for i in range(3):
            for j in range(3):
                new = 0.5 * (gamma * x[i, j] + inverse_t[i, j] / gamma)
                change += (new - x[i, j]) ** 2
                x[i, j] = new
        if change <= 1e-20:  # error now ~ change^2: machine precision
            converged = True
            break
    if converged:
        return x
    u, sigma, vt = np.linalg.svd(matrix)
    factor = u @ vt
    if sigma[2] <= TIE * sigma[0] and np.linalg.det(factor) < 0:
        # A rank-2 matrix (the cross-covariance of two flat patches): flipping the
        # last singular direction changes trace(factor.T @ matrix), the Procrustes
        # objective, by 2 sigma_3 ~ 0, so the rotation and the reflection through
        # the plane fit equally. Which one the SVD returns depends on rounding;
        # take the rotation, so that ties do not follow the last bits (detection
        # grows a flat seed's copies along the map's normal component).
        for i in range(3):
            u[i, 2] = -u[i, 2]
        factor = u @ vt
    return factor


@njit(cache=True, nogil=True)
def _match(
    source,
    used,
    pairs,
    target,
    target_tree,
    target_table,
    M,
    offset,
    source_is_a,
    sums_a,
    sums_b,
    cross,
    stack,
    stack_dist,
):
    """One side of an ICP correspondence pass.

    Pairs every ``source[used]`` point, mapped by ``x -> M @ x + offset``, with
    its exact nearest point of ``target``; adds the pairs, weighted
    ``1 / len(used)``, to the Procrustes sums (``sums_a``, ``sums_b``, ``cross``,
    with the ``a`` side first in each pair), updates ``pairs`` in place.

    Returns ``(mean squared pair distance, whether no pair changed)``.
    """
    frame, dims, cell_start, candidates = target_table
    box_lo, box_hi, left, right, start, stop = target_tree
    weight = 1.0 / used.shape[0]
    error = 0.0
    unchanged = True
    # accumulate in locals (registers), not in the output arrays: the compiler cannot
    # keep array elements in registers across the loop, and the stores cost more than
    # the table lookup
    spx = spy = spz = sbx = sby = sbz = 0.0
    cxx = cxy = cxz = cyx = cyy = cyz = czx = czy = czz = 0.0
    for k in range(used.shape[0]):
        i = used[k]
        sx = source[i, 0]
        sy = source[i, 1]
        sz = source[i, 2]
        qx = M[0, 0] * sx + M[0, 1] * sy + M[0, 2] * sz + offset[0]
        qy = M[1, 0] * sx + M[1, 1] * sy + M[1, 2] * sz + offset[1]
        qz = M[2, 0] * sx + M[2, 1] * sy + M[2, 2] * sz + offset[2]
        # the cell's candidate list where there is one, else the tree
        j = -1
        d2 = np.inf
        fx = (qx - frame[0]) * frame[3]
        fy = (qy - frame[1]) * frame[3]
        fz = (qz - frame[2]) * frame[3]
        if fx >= 0.0 and fy >= 0.0 and fz >= 0.0 and fx < dims[0] and fy < dims[1] and fz < dims[2]:
            cell = (int(fx) * dims[1] + int(fy)) * dims[2] + int(fz)
            for c in range(cell_start[cell], cell_start[cell + 1]):
                p = candidates[c]
                dx = target[p, 0] - qx
                dy = target[p, 1] - qy
                dz = target[p, 2] - qz
                e2 = dx * dx + dy * dy + dz * dz
                if e2 < d2:
                    d2 = e2
                    j = p
        if j < 0:
            j, d2 = tree_nearest(
                qx, qy, qz, target, box_lo, box_hi, left, right, start, stop, stack, stack_dist
            )
        if j != pairs[k]:
            unchanged = False
            pairs[k] = j
        error += d2
        tx = target[j, 0]
        ty = target[j, 1]
        tz = target[j, 2]
        if source_is_a:
            px, py, pz, bx, by, bz = sx, sy, sz, tx, ty, tz
        else:
            px, py, pz, bx, by, bz = tx, ty, tz, sx, sy, sz
        spx += px
        spy += py
        spz += pz
        sbx += bx
        sby += by
        sbz += bz
        cxx += bx * px
        cxy += bx * py
        cxz += bx * pz
        cyx += by * px
        cyy += by * py
        cyz += by * pz
        czx += bz * px
        czy += bz * py
        czz += bz * pz
    sums_a[0] += weight * spx
    sums_a[1] += weight * spy
    sums_a[2] += weight * spz
    sums_b[0] += weight * sbx
    sums_b[1] += weight * sby
    sums_b[2] += weight * sbz
    cross[0, 0] += weight * cxx
    cross[0, 1] += weight * cxy
    cross[0, 2] += weight * cxz
    cross[1, 0] += weight * cyx
    cross[1, 1] += weight * cyy
    cross[1, 2] += weight * cyz
    cross[2, 0] += weight * czx
    cross[2, 1] += weight * czy
    cross[2, 2] += weight * czz
    return error * weight, unchanged


@njit(cache=True, nogil=True)
def _pass(
    a,
    a_tree,
    a_table,
    b,
    b_tree,
    b_table,
    a_used,
    b_used,
    pairs_a,
    pairs_b,
    R,
    t,
    symmetric,
    stack,
    stack_dist,
):
    """Correspondences at ``(R, t)`` and the Procrustes step they imply.

    Returns ``(energy, unchanged, next rotation, next translation)``: the pair
    energy at ``(R, t)`` and the transform minimising it for these pairs, an
    orthogonal matrix found *without* determinant correction (reflections allowed).
    """
    sums_a = np.zeros(3)
    sums_b = np.zeros(3)
    cross = np.zeros((3, 3))
    energy, unchanged = _match(
        a, a_used, pairs_a, b, b_tree, b_table, R, t, True, sums_a, sums_b, cross, stack, stack_dist
    )
    n_sides = 1
    if symmetric:
        # nearest point of R a + t to b  ==  nearest point of a to R^T (b - t)
        back, back_unchanged = _match(
            b,
            b_used,
            pairs_b,
            a,
            a_tree,
            a_table,
            R.T,
            -(R.T @ t),
            False,
            sums_a,
            sums_b,
            cross,
            stack,
            stack_dist,
        )
        energy += back
        unchanged = unchanged and back_unchanged
        n_sides = 2
    mean_a = sums_a / n_sides
    mean_b = sums_b / n_sides
    for r in range(3):
        for c in range(3):
            cross[r, c] -= n_sides * mean_b[r] * mean_a[c]
    R_next = orthogonal_factor(cross)
    return energy, unchanged, R_next, mean_b - R_next @ mean_a


@njit(cache=True, nogil=True)
def run_icp(
    a,
    a_tree,
    a_table,
    b,
    b_tree,
    b_table,
    a_used,
    b_used,
    rotation,
    translation,
    max_iter,
    tol,
    symmetric,
):
    """Point-to-point ICP of cloud ``a`` onto cloud ``b`` from a starting transform.

    The transform maps ``x -> rotation @ x + translation``. Each iteration pairs
    every used point of ``a`` with its nearest point of ``b`` and, when
    ``symmetric``, every used point of ``b`` with its nearest point of the
    transformed ``a``; then it solves the weighted orthogonal Procrustes problem
    over the pairs *without* determinant correction (reflections allowed) and
    re-estimates the translation.

    One-sided (``symmetric=False``) this is the ICP of docs/design.md §3. Symmetric, the
    two pair sets weigh ``1/|a_used|`` and ``1/|b_used|``, so the pair energy *is*
    the Chamfer distance of the used points, and no iteration can raise it
    (nearest neighbours are optimal for a fixed transform, Procrustes for fixed
    pairs): it descends the very score that d_ICP reports.

    Stops when no pair changed (an exact fixed point: the same pairs give the
    same transform forever), after ``max_iter`` updates, or when the energy fell
    by no more than ``tol`` (relative) in one iteration.

    Parameters
    ----------
    a, b : (n, 3), (m, 3) float64
        Prepared points (tree leaf order).
    a_tree, b_tree : tuple of six arrays
        From :func:`build_kdtree`.
    a_table, b_table : tuple of four arrays
        From :func:`build_cell_table`.
    a_used, b_used : (k,) int64, (l,) int64
        Rows taking part (a farthest-point prefix for coarse stages).
    rotation : (3, 3) float64
    translation : (3,) float64
    max_iter : int
    tol : float
        Relative energy decrease below which to stop; ``-inf`` never stops early.
    symmetric : bool

    Returns
    -------
    rotation : (3, 3) float64
    translation : (3,) float64
    iterations : int
        Transform updates made.
    energy : float
        Mean squared pair distance at the returned transform: the Chamfer
        distance of the used points when symmetric, the one-sided term otherwise.
    queries : int
        Nearest-neighbour queries made.
    """
    stack = np.empty(STACK_DEPTH, np.int64)
    stack_dist = np.empty(STACK_DEPTH, np.float64)
    R = rotation.copy()
    t = translation.copy()
    pairs_a = np.full(a_used.shape[0], -1, np.int64)
    pairs_b = np.full(b_used.shape[0], -1, np.int64)
    per_pass = a_used.shape[0] + (b_used.shape[0] if symmetric else 0)
    iterations = 0
    previous = np.inf
    while True:
        energy, unchanged, R_next, t_next = _pass(
            a,
            a_tree,
            a_table,
            b,
            b_tree,
            b_table,
            a_used,
            b_used,
            pairs_a,
            pairs_b,
            R,
            t,
            symmetric,
            stack,
            stack_dist,
        )
        if unchanged or iterations >= max_iter or previous - energy <= tol * energy:
            break
        previous = energy
        R = R_next
        t = t_next
        iterations += 1
    return R, t, iterations, energy, (iterations + 1) * per_pass


@njit(cache=True, nogil=True)
def _least_squares(matrix, rhs):
    """``argmin_x |matrix @ x - rhs|`` for a tall (k, m) matrix with m <= a few.

    Normal equations with a tiny ridge, solved by Gaussian elimination with
    partial pivoting: the Anderson systems are 12 × 5 at most, and
    ``np.linalg.lstsq`` costs seconds of extra compile time under numba.
    """
    m = matrix.shape[1]
    normal = matrix.T @ matrix
    right = matrix.T @ rhs
    ridge = 1e-12 * (np.trace(normal) + 1e-300)
    for i in range(m):
        normal[i, i] += ridge
    for col in range(m):
        pivot = col
        for row in range(col + 1, m):
            if abs(normal[row, col]) > abs(normal[pivot, col]):
                pivot = row
        if pivot != col:
            for c in range(m):
                normal[col, c], normal[pivot, c] = normal[pivot, c], normal[col, c]
            right[col], right[pivot] = right[pivot], right[col]
        for row in range(col + 1, m):
            factor = normal[row, col] / normal[col, col]
            for c in range(col, m):
                normal[row, c] -= factor * normal[col, c]
            right[row] -= factor * right[col]
    solution = np.zeros(m)
    for row in range(m - 1, -1, -1):
        total = right[row]
        for c in range(row + 1, m):
            total -= normal[row, c] * solution[c]
        solution[row] = total / normal[row, row]
    return solution


@njit(cache=True, nogil=True)
def run_icp_accelerated(
    a,
    a_tree,
    a_table,
    b,
    b_tree,
    b_table,
    a_used,
    b_used,
    rotation,
    translation,
    max_iter,
    tol,
    memory,
    give_up_above,
    give_up_after,
):
    """Symmetric ICP (see :func:`run_icp`) with safeguarded Anderson acceleration.

    Point-to-point ICP crawls: near a minimum it moves a little along the
    surface at each step for dozens of iterations. Anderson acceleration
    (type II, ``memory`` past steps, on the 12 entries of ``[R | t]``) extrapolates
    that crawl; the extrapolated matrix is projected back onto O(3). A proposal
    is kept only when its Chamfer energy is below the last accepted one,
    otherwise the plain ICP step is taken and the history cleared, so the
    energy still never rises (Zhang, Yao & Deng, "Fast and Robust Iterative
    Closest Point", 2021, use the same safeguard).

    Same arguments and returns as :func:`run_icp` (always symmetric); ``max_iter``
    counts correspondence passes. A run whose energy is still above
    ``give_up_above`` after ``give_up_after`` passes is abandoned (returned as
    it stands): a multi-start search passes its best result so far times a
    margin, since such a run is very unlikely to end below the best.
    """
    stack = np.empty(STACK_DEPTH, np.int64)
    stack_dist = np.empty(STACK_DEPTH, np.float64)
    pairs_a = np.full(a_used.shape[0], -1, np.int64)
    pairs_b = np.full(b_used.shape[0], -1, np.int64)
    per_pass = a_used.shape[0] + b_used.shape[0]
    x = np.empty(12)
    x[:9] = rotation.ravel()
    x[9:] = translation
    g_history = np.zeros((memory + 1, 12))
    f_history = np.zeros((memory + 1, 12))
    n_history = 0
    best_x = x.copy()
    best_energy = np.inf
    best_step = x.copy()  # plain ICP step from best_x
    passes = 0
    accelerated = False  # x is an Anderson proposal, not yet accepted
    plain_follow = False  # x is the plain step from the previous pass's point
    while True:
        R = x[:9].copy().reshape(3, 3)
        t = x[9:].copy()
        energy, unchanged, R_next, t_next = _pass(
            a,
            a_tree,
            a_table,
            b,
            b_tree,
            b_table,
            a_used,
            b_used,
            pairs_a,
            pairs_b,
            R,
            t,
            True,
            stack,
            stack_dist,
        )
        passes += 1
        if accelerated and energy >= best_energy:
            # rejected: fall back to the plain step from the last accepted point
            n_history = 0
            accelerated = False
            plain_follow = False
            x = best_step.copy()
            if passes > max_iter:
                break
            continue
        converged = best_energy - energy <= tol * energy
        best_energy = energy
        best_x = x.copy()
        best_step[:9] = R_next.ravel()
        best_step[9:] = t_next
        hopeless = passes >= give_up_after and energy > give_up_above
        # same pairs as at the previous point, whose plain step x is: a fixed point
        if (unchanged and plain_follow) or converged or hopeless or passes > max_iter:
            break
        # Anderson step on the fixed-point map x -> G(x)
        g = best_step
        f = g - x
        if n_history <= memory:
            g_history[n_history] = g
            f_history[n_history] = f
            n_history += 1
        else:
            g_history[:-1] = g_history[1:]
            f_history[:-1] = f_history[1:]
            g_history[-1] = g
            f_history[-1] = f
        if n_history >= 2:
            m = n_history - 1
            dF = np.empty((12, m))
            dG = np.empty((12, m))
            for c in range(m):
                dF[:, c] = f_history[c + 1] - f_history[c]
                dG[:, c] = g_history[c + 1] - g_history[c]
            gamma = _least_squares(dF, f)
            proposal = g - dG @ gamma
            proposal[:9] = orthogonal_factor(proposal[:9].copy().reshape(3, 3)).ravel()
            x = proposal
            accelerated = True
            plain_follow = False
        else:
            x = g.copy()
            accelerated = False
            plain_follow = True
    R = best_x[:9].copy().reshape(3, 3)
    return R, best_x[9:].copy(), passes, best_energy, passes * per_pass


@njit(cache=True, nogil=True)
def chamfer(a, a_tree, a_table, b, b_tree, b_table, rotation, translation):
    """Chamfer distance (docs/design.md §3) between ``rotation @ a + translation`` and ``b``."""
    result = run_icp(
        a,
        a_tree,
        a_table,
        b,
        b_tree,
        b_table,
        np.arange(a.shape[0]),
        np.arange(b.shape[0]),
        rotation,
        translation,
        0,
        0.0,
        True,
    )
    return result[3]


@njit(cache=True, nogil=True)
def nearest_many(queries, points, tree, table):
    """Exact nearest neighbours of many queries: ``(rows (q,), squared distances (q,))``.

    The same lookup as :func:`_match` (the cell's candidates, else the tree),
    one query at a time; for tests and tools.
    """
    n = queries.shape[0]
    rows = np.empty(n, np.int64)
    dist2 = np.empty(n)
    stack = np.empty(STACK_DEPTH, np.int64)
    stack_dist = np.empty(STACK_DEPTH, np.float64)
    frame, dims, cell_start, candidates = table
    box_lo, box_hi, left, right, start, stop = tree
    for k in range(n):
        qx = queries[k, 0]
        qy = queries[k, 1]
        qz = queries[k, 2]
        j = -1
        d2 = np.inf
        fx = (qx - frame[0]) * frame[3]
        fy = (qy - frame[1]) * frame[3]
        fz = (qz - frame[2]) * frame[3]
        if fx >= 0.0 and fy >= 0.0 and fz >= 0.0 and fx < dims[0] and fy < dims[1] and fz < dims[2]:
            cell = (int(fx) * dims[1] + int(fy)) * dims[2] + int(fz)
            for c in range(cell_start[cell], cell_start[cell + 1]):
                p = candidates[c]
                e2 = (points[p, 0] - qx) ** 2 + (points[p, 1] - qy) ** 2 + (points[p, 2] - qz) ** 2
                if e2 < d2:
                    d2 = e2
                    j = p
        if j < 0:
            j, d2 = tree_nearest(
                qx, qy, qz, points, box_lo, box_hi, left, right, start, stop, stack, stack_dist
            )
        rows[k] = j
        dist2[k] = d2
    return rows, dist2


@njit(cache=True, nogil=True)
def _transform_gap(r1, t1, r2, t2):
    """Frobenius distance between the stacked ``[R | t]`` of two transforms."""
    total = 0.0
    for i in range(3):
        for j in range(3):
            total += (r1[i, j] - r2[i, j]) ** 2
        total += (t1[i] - t2[i]) ** 2
    return np.sqrt(total)


@njit(cache=True, nogil=True)
def search_pair(
    a,
    a_tree,
    a_table,
    a_prefix,
    b,
    b_tree,
    b_table,
    b_prefix,
    initial,
    stage_points,
    stage_keep,
    stage_tol,
    stage_memory,
    max_iter,
    distinct,
    give_up_ratio,
    give_up_after,
    polish,
    polish_tol,
):
    """Multi-start, coarse-to-fine symmetric ICP of ``a`` onto ``b``.

    Stage ``s`` runs symmetric :func:`run_icp` on the first ``stage_points[s]``
    points of each cloud's farthest-point order (``a_prefix``/``b_prefix`` hold
    that order as rows) from survivors of the previous stage (from every
    ``initial`` matrix for stage 0), Anderson-accelerated where
    ``stage_memory[s] > 0``. Before each stage only the
    ``stage_keep[s]`` lowest-energy survivors that are at least ``distinct``
    apart (:func:`_transform_gap`) go on, so that restarts which fell into the
    same basin are refined once. With all points in the last stage its energy
    is the Chamfer distance. In accelerated stages a run still above
    ``give_up_ratio`` times the stage's best energy so far after
    ``give_up_after`` passes is abandoned. Finally the ``polish`` best results
    are re-run one-sided (the definition's ICP, until its energy falls by no more
    than ``polish_tol``, relative; ``-inf``: to its fixed point) and then
    symmetric again, keeping whichever Chamfer distance is lower.

    Returns ``(chamfer, rotation, translation, queries)`` of the best survivor.
    """
    n_init = initial.shape[0]
    energies = np.zeros(n_init)
    rotations = initial.copy()
    translations = np.zeros((n_init, 3))
    queries = 0
    for stage in range(stage_points.shape[0]):
        order = np.argsort(energies, kind="mergesort")
        kept = np.empty(order.shape[0], np.int64)
        n_kept = 0
        for candidate in order:
            if n_kept >= stage_keep[stage]:
                break
            duplicate = False
            for m in range(n_kept):
                other = kept[m]
                if (
                    _transform_gap(
                        rotations[candidate],
                        translations[candidate],
                        rotations[other],
                        translations[other],
                    )
                    < distinct
                ):
                    duplicate = True
                    break
            if not duplicate:
                kept[n_kept] = candidate
                n_kept += 1
        a_used = a_prefix[: min(stage_points[stage], a_prefix.shape[0])]
        b_used = b_prefix[: min(stage_points[stage], b_prefix.shape[0])]
        new_energies = np.empty(n_kept)
        new_rotations = np.empty((n_kept, 3, 3))
        new_translations = np.empty((n_kept, 3))
        best_here = np.inf
        for m in range(n_kept):
            k = kept[m]
            if stage_memory[stage] > 0:
                R, t, _, energy, used = run_icp_accelerated(
                    a,
                    a_tree,
                    a_table,
                    b,
                    b_tree,
                    b_table,
                    a_used,
                    b_used,
                    rotations[k],
                    translations[k],
                    max_iter,
                    stage_tol[stage],
                    stage_memory[stage],
                    best_here * give_up_ratio,
                    give_up_after,
                )
            else:
                R, t, _, energy, used = run_icp(
                    a,
                    a_tree,
                    a_table,
                    b,
                    b_tree,
                    b_table,
                    a_used,
                    b_used,
                    rotations[k],
                    translations[k],
                    max_iter,
                    stage_tol[stage],
                    True,
                )
            best_here = min(best_here, energy)
            new_energies[m] = energy
            new_rotations[m] = R
            new_translations[m] = t
            queries += used
        energies = new_energies
        rotations = new_rotations
        translations = new_translations
    # Polish: symmetric ICP can stall where one-sided ICP still slides; a
    # one-sided run followed by a symmetric one from there often ends lower.
    # The result replaces the candidate only when its Chamfer distance is lower.
    order = np.argsort(energies, kind="mergesort")
    a_all = np.arange(a.shape[0])
    b_all = np.arange(b.shape[0])
    last_tol = stage_tol[stage_tol.shape[0] - 1]
    for m in range(min(polish, order.shape[0])):
        k = order[m]
        R, t, _, _, used = run_icp(
            a,
            a_tree,
            a_table,
            b,
            b_tree,
            b_table,
            a_all,
            b_all,
            rotations[k],
            translations[k],
            max_iter,
            polish_tol,
            False,
        )
        queries += used
        R, t, _, energy, used = run_icp_accelerated(
            a,
            a_tree,
            a_table,
            b,
            b_tree,
            b_table,
            a_all,
            b_all,
            R,
            t,
            max_iter,
            last_tol,
            5,
            np.inf,
            max_iter + 1,
        )
        queries += used
        if energy < energies[k]:
            energies[k] = energy
            rotations[k] = R
            translations[k] = t
    best = int(np.argmin(energies))
    return energies[best], rotations[best], translations[best], queries


@njit(cache=True, nogil=True)
def literal_pair(a, a_tree, a_table, b, b_tree, b_table, initial, max_iter):
    """docs/design.md §3 verbatim: one-sided ICP from every initial matrix, Chamfer-scored.

    Returns ``(chamfer, rotation, translation, queries)`` of the best restart.
    """
    a_used = np.arange(a.shape[0])
    b_used = np.arange(b.shape[0])
    best = np.inf
    best_rotation = np.eye(3)
    best_translation = np.zeros(3)
    queries = 0
    for k in range(initial.shape[0]):
        R, t, _, _, used = run_icp(
            a,
            a_tree,
            a_table,
            b,
            b_tree,
            b_table,
            a_used,
            b_used,
            initial[k],
            np.zeros(3),
            max_iter,
            -np.inf,
            False,
        )
        queries += used
        score = chamfer(a, a_tree, a_table, b, b_tree, b_table, R, t)
        if score < best:
            best = score
            best_rotation = R
            best_translation = t
    return best, best_rotation, best_translation, queries
