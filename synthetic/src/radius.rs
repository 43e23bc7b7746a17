//! Spectral radius of a large, sparse or block-structured matrix without a dense Schur
//! decomposition of the whole matrix: strongly connected components of the nonzero pattern,
//! then an eigenvalues-only Hessenberg QR on each cyclic component.
//!
//! Why the result equals the dense one: order the components of the directed graph
//! i → j ⇔ a_ij ≠ 0 topologically (Tarjan 1972). The symmetric permutation P A Pᵀ to that
//! order is block upper triangular with the components as diagonal blocks (the Frobenius
//! normal form), and P A Pᵀ is similar to A, so the spectrum of A is the union of the spectra
//! of the diagonal blocks: ρ(A) = max over components C of ρ(A[C, C]). A component of one
//! vertex contributes its diagonal entry (0 when there is no self-loop: the DAG part of a
//! matrix has spectral radius 0). Only the cyclic components need an eigenvalue computation,
//! each on its own block, so the cost is O(n² + Σ_C |C|³) instead of O(n³).

use nalgebra::DMatrix;

use crate::error::{Result, SynthError};
use crate::linalg::spectral_radius;

/// Up to this order the dense real Schur form (nalgebra, via
/// [`adacred_causal::population::spectral_radius`]) is used on the whole matrix, exactly as
/// before this module existed: its cost is below 0.1 s there, and models of that size keep
/// bit-identical weights. Larger matrices go through the component decomposition.
pub const DENSE_SCHUR_MAX: usize = 256;

/// ρ(A) = max |λ| of a square matrix with finite entries, by components (see the module docs).
///
/// Up to [`DENSE_SCHUR_MAX`] rows this is [`spectral_radius`] itself. Above, every strongly
/// connected component of the nonzero pattern of at most [`DENSE_SCHUR_MAX`] vertices gets
/// [`spectral_radius`] on its block, larger ones an eigenvalues-only Hessenberg QR iteration
/// (Golub & Van Loan Alg. 7.5.2; falling back to [`spectral_radius`] should it not converge).
///
/// # Complexity
/// O(n²) to scan the pattern plus O(|C|³) per cyclic component C (≈ 10 |C|³ flops for the
/// large ones).
///
/// # Errors
/// [`SynthError::InvalidArgument`] for a non-square matrix or a non-finite entry.
///
/// ```
/// use adacred_synthetic::linalg::component_spectral_radius;
/// use nalgebra::DMatrix;
/// // a 600-cycle with weight 0.5 on each edge (ρ = 0.5) and a DAG tail (no cycle, ρ = 0)
/// let n = 1000;
/// let mut a = DMatrix::zeros(n, n);
/// for i in 0..600 {
///     a[(i, (i + 1) % 600)] = 0.5;
/// }
/// for i in 600..n - 1 {
///     a[(i + 1, i)] = 3.0;
/// }
/// assert!((component_spectral_radius(&a).unwrap() - 0.5).abs() < 1e-12);
/// ```
pub fn component_spectral_radius(a: &DMatrix<f64>) -> Result<f64> {
    let n = a.nrows();
    if n != a.ncols() {
        return Err(SynthError::InvalidArgument {
            name: "matrix",
            value: format!("{} × {}", n, a.ncols()),
            allowed: "a square matrix".into(),
        });
    }
    if let Some(v) = a.iter().find(|v| !v.is_finite()) {
        return Err(SynthError::InvalidArgument {
            name: "matrix",
            value: format!("entry {v}"),
            allowed: "finite entries".into(),
        });
    }
    if n <= DENSE_SCHUR_MAX {
        return Ok(spectral_radius(a)?);
    }
    // adjacency i → j for a_ij ≠ 0, i ≠ j (column-major scan)
    let mut out_deg = vec![0usize; n + 1];
    for j in 0..n {
        for (i, &x) in a.column(j).iter().enumerate() {
            if x != 0.0 && i != j {
                out_deg[i + 1] += 1;
            }
        }
    }
    for i in 0..n {
        out_deg[i + 1] += out_deg[i];
    }
    let ptr = out_deg;
    let mut fill = ptr.clone();
    let mut adj = vec![0usize; ptr[n]];
    for j in 0..n {
        for (i, &x) in a.column(j).iter().enumerate() {
            if x != 0.0 && i != j {
                adj[fill[i]] = j;
                fill[i] += 1;
            }
        }
    }
    let mut rho = 0.0f64;
    for comp in strongly_connected_components(n, &ptr, &adj) {
        let r = if comp.len() == 1 {
            a[(comp[0], comp[0])].abs()
        } else {
            let block = DMatrix::from_fn(comp.len(), comp.len(), |i, j| a[(comp[i], comp[j])]);
            if comp.len() <= DENSE_SCHUR_MAX {
                spectral_radius(&block)?
            } else {
                match hessenberg_qr_radius(&block) {
                    Some(r) => r,
                    None => spectral_radius(&block)?,
                }
            }
        };
        rho = rho.max(r);
    }
    Ok(rho)
}

/// The strongly connected components of the graph with adjacency lists `adj[ptr[v]..ptr[v+1]]`,
/// each with its vertices in increasing order (Tarjan 1972, iterative so that deep graphs cannot
/// overflow the stack). O(n + edges).
fn strongly_connected_components(n: usize, ptr: &[usize], adj: &[usize]) -> Vec<Vec<usize>> {
    const NONE: usize = usize::MAX;
    let mut index = vec![NONE; n];
    let mut low = vec![0usize; n];
    let mut on_stack = vec![false; n];
    let mut stack: Vec<usize> = Vec::new();
    // call stack of (vertex, next edge position)
    let mut calls: Vec<(usize, usize)> = Vec::new();
    let mut next = 0usize;
    let mut comps = Vec::new();
    for root in 0..n {
        if index[root] != NONE {
            continue;
        }
        calls.push((root, ptr[root]));
        index[root] = next;
        low[root] = next;
        next += 1;
        stack.push(root);
        on_stack[root] = true;
        while let Some(&mut (v, ref mut pos)) = calls.last_mut() {
            if *pos < ptr[v + 1] {
                let w = adj[*pos];
                *pos += 1;
                if index[w] == NONE {
                    index[w] = next;
                    low[w] = next;
                    next += 1;
                    stack.push(w);
                    on_stack[w] = true;
                    calls.push((w, ptr[w]));
                } else if on_stack[w] {
                    low[v] = low[v].min(index[w]);
                }
            } else {
                calls.pop();
                if let Some(&(parent, _)) = calls.last() {
                    low[parent] = low[parent].min(low[v]);
                }
                if low[v] == index[v] {
                    let mut comp = Vec::new();
                    loop {
                        let w = stack.pop().expect("v is on the stack");
                        on_stack[w] = false;
                        comp.push(w);
                        if w == v {
                            break;
                        }
                    }
                    comp.sort_unstable();
                    comps.push(comp);
                }
            }
        }
    }
    comps
}

/// ρ(A) from the eigenvalues alone: Householder reduction to upper Hessenberg form, then the
/// implicit double-shift (Francis) QR iteration applied only to the active window, as when no
/// Schur vectors are wanted (Golub & Van Loan, Matrix Computations, 4th ed., Alg. 7.4.2,
/// 7.5.1, 7.5.2; exceptional shifts after 10 and 20 stalled steps as in EISPACK `hqr`).
/// About 10 n³ flops against ≈ 25 n³ for a full real Schur form with vectors.
///
/// `None` if the iteration does not converge within 30·n steps (then use the Schur form).
/// `a` must be square with finite entries (checked by the caller).
pub(crate) fn hessenberg_qr_radius(a: &DMatrix<f64>) -> Option<f64> {
    let n = a.nrows();
    debug_assert_eq!(n, a.ncols(), "square");
    if n == 0 {
        return Some(0.0);
    }
    // row-major copy: h[i * n + j]
    let mut h = vec![0.0f64; n * n];
    for i in 0..n {
        for j in 0..n {
            h[i * n + j] = a[(i, j)];
        }
    }
    hessenberg(&mut h, n);
    francis_radius(&mut h, n)
}

/// In-place Householder reduction of the row-major n × n `h` to upper Hessenberg form
/// (a similarity: Q A Qᵀ).
fn hessenberg(h: &mut [f64], n: usize) {
    let mut v = vec![0.0f64; n];
    let mut w = vec![0.0f64; n];
    for k in 0..n.saturating_sub(2) {
        let len = n - k - 1;
        let mut scale = 0.0f64;
        for i in 0..len {
            scale = scale.max(h[(k + 1 + i) * n + k].abs());
        }
        if scale == 0.0 {
            continue;
        }
        let mut norm2 = 0.0;
        for i in 0..len {
            v[i] = h[(k + 1 + i) * n + k] / scale;
            norm2 += v[i] * v[i];
        }
        let norm = norm2.sqrt();
        let alpha = if v[0] >= 0.0 { -norm } else { norm };
        // v = x − α e1 (scaled); H ← (I − β v vᵀ) H (I − β v vᵀ), β = 2 / vᵀv
        let vtv = norm2 - v[0] * v[0] + (v[0] - alpha) * (v[0] - alpha);
        v[0] -= alpha;
        if vtv == 0.0 {
            continue;
        }
        let beta = 2.0 / vtv;
        // left: rows k+1.., columns k..
        w[k..n].iter_mut().for_each(|x| *x = 0.0);
        for i in 0..len {
            let vi = v[i];
            let row = &h[(k + 1 + i) * n..(k + 2 + i) * n];
            for j in k..n {
                w[j] += vi * row[j];
            }
        }
        for i in 0..len {
            let f = beta * v[i];
            let row = &mut h[(k + 1 + i) * n..(k + 2 + i) * n];
            for j in k..n {
                row[j] -= f * w[j];
            }
        }
        // right: all rows, columns k+1..
        for i in 0..n {
            let row = &mut h[i * n + k + 1..(i + 1) * n];
            let s: f64 = row.iter().zip(&v[..len]).map(|(x, y)| x * y).sum();
            let f = beta * s;
            for (x, y) in row.iter_mut().zip(&v[..len]) {
                *x -= f * y;
            }
        }
        h[(k + 1) * n + k] = alpha * scale;
        for i in 1..len {
            h[(k + 1 + i) * n + k] = 0.0;
        }
    }
}

/// Applies the reflector I − β v vᵀ (v of length `len` ≤ 3, starting at row/column `k`) to
/// rows k..k+len, columns `cols`, and to columns k..k+len, rows `rows`.
fn reflect(
    h: &mut [f64],
    n: usize,
    k: usize,
    v: &[f64],
    beta: f64,
    cols: std::ops::RangeInclusive<usize>,
    rows: std::ops::RangeInclusive<usize>,
) {
    let len = v.len();
    // rows k..k+len as separate slices, so the column loop vectorizes
    let (c0, c1) = (*cols.start(), *cols.end() + 1);
    let (r0, rest) = h[k * n..].split_at_mut(n);
    let (r1, rest) = rest.split_at_mut(n);
    if len == 3 {
        let r2 = &mut rest[..n];
        let (v0, v1, v2) = (v[0], v[1], v[2]);
        for ((a, b), c) in r0[c0..c1]
            .iter_mut()
            .zip(&mut r1[c0..c1])
            .zip(&mut r2[c0..c1])
        {
            let f = beta * (v0 * *a + v1 * *b + v2 * *c);
            *a -= f * v0;
            *b -= f * v1;
            *c -= f * v2;
        }
    } else {
        let (v0, v1) = (v[0], v[1]);
        for (a, b) in r0[c0..c1].iter_mut().zip(&mut r1[c0..c1]) {
            let f = beta * (v0 * *a + v1 * *b);
            *a -= f * v0;
            *b -= f * v1;
        }
    }
    for i in rows {
        let row = &mut h[i * n + k..i * n + k + len];
        let s: f64 = row.iter().zip(v).map(|(x, y)| x * y).sum();
        let f = beta * s;
        for (x, y) in row.iter_mut().zip(v) {
            *x -= f * y;
        }
    }
}

/// A Householder vector v (v₀ = 1 implied by β) for x: (I − β v vᵀ) x = α e₁. `None` for x = 0.
fn house(x: &[f64]) -> Option<(Vec<f64>, f64)> {
    let norm = x.iter().map(|t| t * t).sum::<f64>().sqrt();
    if norm == 0.0 {
        return None;
    }
    let alpha = if x[0] >= 0.0 { -norm } else { norm };
    let mut v = x.to_vec();
    v[0] -= alpha;
    let vtv: f64 = v.iter().map(|t| t * t).sum();
    if vtv == 0.0 {
        return None;
    }
    Some((v, 2.0 / vtv))
}

/// Largest eigenvalue modulus of the row-major upper Hessenberg `h` (destroyed).
fn francis_radius(h: &mut [f64], n: usize) -> Option<f64> {
    let at = |h: &[f64], i: usize, j: usize| h[i * n + j];
    let mut norm = 0.0f64;
    for i in 0..n {
        for j in i.saturating_sub(1)..n {
            norm = norm.max(at(h, i, j).abs());
        }
    }
    if norm == 0.0 {
        return Some(0.0);
    }
    let eps = f64::EPSILON;
    let mut rho = 0.0f64;
    let mut hi = n - 1; // active window lo..=hi
    let mut stalled = 0usize;
    let mut steps = 0usize;
    loop {
        // deflation: the lowest l with a negligible h[l][l-1] above which the window starts
        let mut lo = hi;
        while lo > 0 {
            let s = at(h, lo - 1, lo - 1).abs() + at(h, lo, lo).abs();
            let s = if s == 0.0 { norm } else { s };
            if at(h, lo, lo - 1).abs() <= eps * s {
                h[lo * n + lo - 1] = 0.0;
                break;
            }
            lo -= 1;
        }
        if lo == hi {
            rho = rho.max(at(h, hi, hi).abs());
            stalled = 0;
            if hi == 0 {
                return Some(rho);
            }
            hi -= 1;
            continue;
        }
        if lo + 1 == hi {
            let (p, q) = (at(h, hi - 1, hi - 1), at(h, hi - 1, hi));
            let (r, s) = (at(h, hi, hi - 1), at(h, hi, hi));
            let mid = 0.5 * (p + s);
            let half = 0.5 * (p - s);
            let disc = half * half + q * r;
            let modulus = if disc >= 0.0 {
                mid.abs() + disc.sqrt()
            } else {
                (mid * mid - disc).sqrt()
            };
            rho = rho.max(modulus);
            stalled = 0;
            if hi < 2 {
                return Some(rho);
            }
            hi -= 2;
            continue;
        }
        steps += 1;
        stalled += 1;
        if steps > 30 * n {
            return None;
        }
        // shifts: the eigenvalues of the trailing 2 × 2 (trace s, determinant t)
        let (s, t) = if stalled == 10 || stalled == 20 {
            // the pair h_nn + 0.75 x ± 0.66 x i (trace, determinant)
            let x = at(h, hi, hi - 1).abs() + at(h, hi - 1, hi - 2).abs();
            let u = at(h, hi, hi);
            (2.0 * u + 1.5 * x, u * u + 1.5 * u * x + x * x)
        } else {
            let (p, q) = (at(h, hi - 1, hi - 1), at(h, hi - 1, hi));
            let (r, u) = (at(h, hi, hi - 1), at(h, hi, hi));
            (p + u, p * u - q * r)
        };
        let (h00, h01, h10, h11) = (
            at(h, lo, lo),
            at(h, lo, lo + 1),
            at(h, lo + 1, lo),
            at(h, lo + 1, lo + 1),
        );
        let h21 = at(h, lo + 2, lo + 1);
        let mut x = h00 * h00 + h01 * h10 - s * h00 + t;
        let mut y = h10 * (h00 + h11 - s);
        let mut z = h10 * h21;
        for k in lo..hi - 1 {
            if let Some((v, beta)) = house(&[x, y, z]) {
                let c0 = if k > lo { k - 1 } else { lo };
                let rmax = (k + 3).min(hi);
                reflect(h, n, k, &v, beta, c0..=hi, lo..=rmax);
                if k > lo {
                    h[(k + 1) * n + k - 1] = 0.0;
                    h[(k + 2) * n + k - 1] = 0.0;
                }
            }
            x = at(h, k + 1, k);
            y = at(h, k + 2, k);
            if k + 3 <= hi {
                z = at(h, k + 3, k);
            }
        }
        if let Some((v, beta)) = house(&[x, y]) {
            let k = hi - 1;
            reflect(h, n, k, &v, beta, (k - 1).max(lo)..=hi, lo..=hi);
            if k > lo {
                h[(k + 1) * n + k - 1] = 0.0;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::ChaCha8Rng;
    use rand::{RngExt, SeedableRng};

    fn random_sparse(n: usize, density: f64, self_loops: bool, seed: u64) -> DMatrix<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        DMatrix::from_fn(n, n, |i, j| {
            if (i == j && self_loops) || rng.random::<f64>() < density {
                rng.random_range(-1.0..1.0)
            } else {
                0.0
            }
        })
    }

    // Tolerance: both are backward stable (backward error ~ n·eps·‖A‖); for these random,
    // non-defective matrices the extreme eigenvalues are well conditioned, so 1e-10 relative
    // sits far above the rounding of either computation and far below any real disagreement.
    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-10 * a.abs().max(b.abs()).max(1.0)
    }

    #[test]
    fn hessenberg_qr_agrees_with_the_schur_form() {
        for (n, density, seed) in [
            (3, 1.0, 1),
            (5, 0.5, 2),
            (17, 0.3, 3),
            (60, 0.1, 4),
            (100, 0.05, 5),
            (120, 1.0, 6),
        ] {
            for self_loops in [false, true] {
                let a = random_sparse(n, density, self_loops, seed);
                let dense = spectral_radius(&a).unwrap();
                let qr = hessenberg_qr_radius(&a).unwrap();
                assert!(close(dense, qr), "n = {n}: Schur {dense} vs QR {qr}");
            }
        }
        // rotation by 90° scaled by 0.5 (complex pair), a diagonal, the zero matrix
        let rot = DMatrix::from_row_slice(2, 2, &[0.0, -0.5, 0.5, 0.0]);
        assert!(close(hessenberg_qr_radius(&rot).unwrap(), 0.5));
        let diag = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![0.1, -0.7, 0.3, 0.2]));
        assert!(close(hessenberg_qr_radius(&diag).unwrap(), 0.7));
        assert_eq!(hessenberg_qr_radius(&DMatrix::zeros(4, 4)), Some(0.0));
    }

    #[test]
    fn components_agree_with_the_dense_schur_form() {
        // sizes above DENSE_SCHUR_MAX so that the component path runs: sparse random (many
        // small components), a giant component, block structure with a DAG part
        for (n, density, self_loops, seed) in [
            (300, 0.002, true, 11),
            (300, 0.002, false, 12),
            (300, 0.02, true, 13),
            (400, 0.004, true, 14),
        ] {
            let a = random_sparse(n, density, self_loops, seed);
            let dense = spectral_radius(&a).unwrap();
            let comp = component_spectral_radius(&a).unwrap();
            assert!(
                close(dense, comp),
                "n = {n}, p = {density}: {dense} vs {comp}"
            );
        }
        // a strictly lower triangular (DAG) matrix is nilpotent: exactly 0
        let mut dag = random_sparse(300, 0.05, false, 15);
        for i in 0..300 {
            for j in i..300 {
                dag[(i, j)] = 0.0;
            }
        }
        assert_eq!(component_spectral_radius(&dag).unwrap(), 0.0);
        // small matrices take the dense path unchanged (bit-identical)
        let small = random_sparse(50, 0.1, true, 16);
        assert_eq!(
            component_spectral_radius(&small).unwrap(),
            spectral_radius(&small).unwrap()
        );
        assert!(component_spectral_radius(&DMatrix::zeros(2, 3)).is_err());
        let mut nan = DMatrix::zeros(300, 300);
        nan[(1, 2)] = f64::NAN;
        assert!(component_spectral_radius(&nan).is_err());
    }

    #[test]
    fn sampled_structures_agree_with_the_dense_schur_form() {
        use crate::config::StructureSpec;
        // the generator's own structures (self-loops, a spanning forest to the reward,
        // distractors), signed weights as the rescale sees them, and |W| for nonlinear models
        for (d, density, seed) in [
            (40, 0.1, 1),
            (100, 0.02, 2),
            (300, 0.01, 3),
            (300, 0.003, 4),
        ] {
            let spec = StructureSpec {
                d,
                n_distractors: d / 10,
                density_gg: density,
                ..Default::default()
            };
            let masks = crate::sample_structure(&spec, seed).unwrap();
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let w = DMatrix::from_fn(d, d, |i, j| {
                if masks.g_to_g(i, j) {
                    rng.random_range(0.5..1.0) * if rng.random::<bool>() { 1.0 } else { -1.0 }
                } else {
                    0.0
                }
            });
            for m in [w.clone(), w.abs()] {
                let dense = spectral_radius(&m).unwrap();
                let comp = component_spectral_radius(&m).unwrap();
                assert!(
                    close(dense, comp),
                    "d = {d}: Schur {dense} vs components {comp}"
                );
                let qr = hessenberg_qr_radius(&m).unwrap();
                assert!(close(dense, qr), "d = {d}: Schur {dense} vs QR {qr}");
            }
        }
    }

    #[test]
    fn tarjan_finds_cycles_and_singletons() {
        // 0 → 1 → 2 → 0, 2 → 3, 3 → 4 → 3, 5 alone
        let edges = [(0, 1), (1, 2), (2, 0), (2, 3), (3, 4), (4, 3)];
        let n = 6;
        let mut ptr = vec![0usize; n + 1];
        for &(i, _) in &edges {
            ptr[i + 1] += 1;
        }
        for i in 0..n {
            ptr[i + 1] += ptr[i];
        }
        let mut fill = ptr.clone();
        let mut adj = vec![0; edges.len()];
        for &(i, j) in &edges {
            adj[fill[i]] = j;
            fill[i] += 1;
        }
        let mut comps = strongly_connected_components(n, &ptr, &adj);
        comps.sort();
        assert_eq!(comps, vec![vec![0, 1, 2], vec![3, 4], vec![5]]);
    }
}
