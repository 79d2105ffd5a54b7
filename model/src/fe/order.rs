//! A fill-reducing ordering for the structured box: geometric nested dissection.
//!
//! The unknowns sit on a grid of columns `i` and slots `s` (ST, BM, SV stacked across the box).
//! A set is split at the median of its longer extent; the nodes of the lower half that touch
//! the upper half form the separator, which is ordered after both halves. Because the separator
//! is taken from the graph (neighbours in the matrix pattern), it is valid whatever the stencil
//! spans; on this grid it is one line of nodes. The recursion gives the `O(n^{3/2})` work and
//! `O(n log n)` fill of nested dissection, and large dense separators that the supernodal
//! factorisation turns into BLAS-3 work.

/// Sets at or below this size are ordered as they come.
const LEAF: usize = 24;

/// `perm[k]` = the unknown placed at position `k`, for the symmetric pattern
/// (`col_ptr`, `row_idx`) and grid coordinates `coords`.
pub(crate) fn nested_dissection(col_ptr: &[usize], row_idx: &[usize], coords: &[(u32, u32)]) -> Vec<usize> {
    let n = coords.len();
    let mut nodes: Vec<usize> = (0..n).collect();
    let mut stamp = vec![0u32; n];
    let mut next_stamp = 1u32;
    let mut out = Vec::with_capacity(n);
    dissect(&mut nodes, col_ptr, row_idx, coords, &mut stamp, &mut next_stamp, &mut out);
    out
}

fn dissect(
    nodes: &mut [usize],
    col_ptr: &[usize],
    row_idx: &[usize],
    coords: &[(u32, u32)],
    stamp: &mut [u32],
    next_stamp: &mut u32,
    out: &mut Vec<usize>,
) {
    if nodes.len() <= LEAF {
        out.extend_from_slice(nodes);
        return;
    }
    let (mut lo, mut hi) = ((u32::MAX, u32::MAX), (0u32, 0u32));
    for &v in nodes.iter() {
        let (i, s) = coords[v];
        lo = (lo.0.min(i), lo.1.min(s));
        hi = (hi.0.max(i), hi.1.max(s));
    }
    let along_x = hi.0 - lo.0 >= hi.1 - lo.1;
    let key = |v: usize| if along_x { coords[v].0 } else { coords[v].1 };
    let mid = nodes.len() / 2;
    nodes.select_nth_unstable_by_key(mid, |&v| key(v));
    let mut split = key(nodes[mid]);
    // Lower part: key <= split; make sure both parts are non-empty.
    let (kmin, kmax) = if along_x { (lo.0, hi.0) } else { (lo.1, hi.1) };
    if split >= kmax {
        split = kmax - 1;
    }
    if split < kmin {
        split = kmin;
    }
    // Partition in place: lower first.
    let mut n_lower = 0;
    for k in 0..nodes.len() {
        if key(nodes[k]) <= split {
            nodes.swap(k, n_lower);
            n_lower += 1;
        }
    }
    let stamp_upper = *next_stamp;
    *next_stamp += 1;
    let (lower, upper) = nodes.split_at_mut(n_lower);
    for &v in upper.iter() {
        stamp[v] = stamp_upper;
    }
    // Separator: lower nodes with a neighbour in the upper part; move them to the end of `lower`.
    let mut n_inner = 0;
    for k in 0..lower.len() {
        let v = lower[k];
        let touches = row_idx[col_ptr[v]..col_ptr[v + 1]].iter().any(|&u| stamp[u] == stamp_upper);
        if !touches {
            lower.swap(k, n_inner);
            n_inner += 1;
        }
    }
    let (inner, separator) = lower.split_at_mut(n_inner);
    let separator: Vec<usize> = separator.to_vec();
    dissect(inner, col_ptr, row_idx, coords, stamp, next_stamp, out);
    dissect(upper, col_ptr, row_idx, coords, stamp, next_stamp, out);
    out.extend_from_slice(&separator);
}
