//! Oracles that share no code with `adacred-causal`'s graph, d-separation or population
//! modules: they read the masks through their accessors only and build everything else here.
//!
//! - [`WindowGraph`]: the DBN unrolled over slices 0..=H with a parentless first slice (policy
//!   edges g_{j,t} → a_{k,t} inside every slice, r_0 a root), built from the structural
//!   equations of docs/THEORY.md, *Definitions*;
//! - [`FieldSem`]: a linear SEM on that graph with time-homogeneous weights and noise
//!   variances drawn uniformly from the prime field F_p, p = 2⁶¹ − 1, and the exact test
//!   "ρ(x, y | Z) = 0" in it: det Σ[{x} ∪ Z, {y} ∪ Z] = 0 (by the Schur complement,
//!   det Σ[xZ, yZ] = det Σ_ZZ · σ_{xy·Z});
//! - [`WindowGraph::active_paths`]: every simple active path between two nodes, by
//!   depth-first search over path prefixes checked against Pearl's definition (a collider is
//!   in An(Z), any other interior node is outside Z).
//!
//! **Why the field oracle decides d-separation.** Σ = L D Lᵀ with L = (I − W)⁻¹, so every
//! entry of Σ, and det Σ[xZ, yZ], is a polynomial with integer coefficients in the weights and
//! variances. It is identically zero when x ⟂_d y | Z (the Markov property of linear SEMs) and
//! not identically zero otherwise (faithfulness of linear-Gaussian SEMs: Spirtes, Glymour &
//! Scheines 2000, Thm 3.2; Meek 1995 — the statement "for almost every parameter"). The
//! weights here are tied across slices (the stationary model of the crate), so "not
//! identically zero" is a property of the tied family too, and a failure of the ⇔ would be a
//! d-connected query that vanishes in every time-homogeneous model. By Schwartz–Zippel a
//! nonzero polynomial of degree δ vanishes at a uniform point of F_p with probability ≤ δ/p;
//! here δ ≤ (|Z| + 1)(2n + 1) < 10⁵ for the graphs used (n < 500 nodes, |Z| < 60), so a false
//! zero has probability < 5·10⁻¹⁴ per query. Σ_ZZ itself is checked nonsingular.

use adacred_causal::{Masks, Node, Var};
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};

/// The field modulus, the Mersenne prime 2⁶¹ − 1.
pub const P: u64 = (1 << 61) - 1;

fn reduce(x: u128) -> u64 {
    // x = hi·2⁶¹ + lo ≡ hi + lo (mod 2⁶¹ − 1)
    let lo = (x as u64) & P;
    let hi = (x >> 61) as u64;
    let mut s = lo + (hi & P) + (hi >> 61);
    while s >= P {
        s -= P;
    }
    s
}

/// a · b mod p.
pub fn mul(a: u64, b: u64) -> u64 {
    reduce(a as u128 * b as u128)
}

/// a + b mod p (a, b < p).
pub fn add(a: u64, b: u64) -> u64 {
    let s = a + b;
    if s >= P { s - P } else { s }
}

/// a − b mod p (a, b < p).
pub fn sub(a: u64, b: u64) -> u64 {
    if a >= b { a - b } else { a + P - b }
}

/// a⁻¹ mod p (Fermat), a ≠ 0.
pub fn inv(a: u64) -> u64 {
    let (mut base, mut e, mut acc) = (a, P - 2, 1u64);
    while e > 0 {
        if e & 1 == 1 {
            acc = mul(acc, base);
        }
        base = mul(base, base);
        e >>= 1;
    }
    acc
}

/// The determinant of a square matrix over F_p (Gaussian elimination).
pub fn det(mut a: Vec<Vec<u64>>) -> u64 {
    let n = a.len();
    let mut d = 1u64;
    for c in 0..n {
        let Some(piv) = (c..n).find(|&r| a[r][c] != 0) else {
            return 0;
        };
        if piv != c {
            a.swap(piv, c);
            d = sub(0, d);
        }
        d = mul(d, a[c][c]);
        let iv = inv(a[c][c]);
        for r in c + 1..n {
            if a[r][c] == 0 {
                continue;
            }
            let f = mul(a[r][c], iv);
            let (top, bottom) = a.split_at_mut(r);
            for (x, &p) in bottom[0][c..].iter_mut().zip(&top[c][c..]) {
                *x = sub(*x, mul(f, p));
            }
        }
    }
    d
}

/// The template edge an unrolled edge comes from: (child local index, parent local index,
/// lag), the key that ties its weight across slices.
type EdgeKey = (usize, usize, usize);

/// The DBN unrolled over slices 0..=H, built here from the masks (docs/THEORY.md,
/// *Definitions*): for t ≥ 1, g_{j,t-1} → g_{i,t} (`g_to_g[i][j]`), a_{k,t-1} → g_{i,t},
/// r_{t-1} → g_{i,t}, g_{i,t-1} → r_t, a_{k,t-1} → r_t; in every slice t ≥ 0 the policy edges
/// g_{j,t} → a_{k,t} when `with_policy`. Slice 0 has no parents from outside itself.
#[derive(Debug, Clone)]
pub struct WindowGraph {
    d: usize,
    m: usize,
    horizon: usize,
    /// parents of each node, with the template key of the edge
    parents: Vec<Vec<(usize, EdgeKey)>>,
    children: Vec<Vec<usize>>,
}

impl WindowGraph {
    /// The graph of `masks` over slices 0..=`horizon`, with or without the policy edges.
    pub fn new(masks: &Masks, horizon: usize, with_policy: bool) -> Self {
        let (d, m) = (masks.d(), masks.m());
        let w = d + m + 1;
        let n = (horizon + 1) * w;
        let mut parents = vec![Vec::new(); n];
        for t in 0..=horizon {
            let at = |l: usize| t * w + l;
            let before = |l: usize| (t - 1) * w + l;
            let r = d + m;
            if t >= 1 {
                for i in 0..d {
                    for j in 0..d {
                        if masks.g_to_g(i, j) {
                            parents[at(i)].push((before(j), (i, j, 1)));
                        }
                    }
                    for k in 0..m {
                        if masks.a_to_g(i, k) {
                            parents[at(i)].push((before(d + k), (i, d + k, 1)));
                        }
                    }
                    if masks.r_to_g(i) {
                        parents[at(i)].push((before(r), (i, r, 1)));
                    }
                    if masks.g_to_r(i) {
                        parents[at(r)].push((before(i), (r, i, 1)));
                    }
                }
                for k in 0..m {
                    if masks.a_to_r(k) {
                        parents[at(r)].push((before(d + k), (r, d + k, 1)));
                    }
                }
            }
            if with_policy && masks.has_policy() {
                for k in 0..m {
                    for j in 0..d {
                        if masks.policy(k, j) {
                            parents[at(d + k)].push((at(j), (d + k, j, 0)));
                        }
                    }
                }
            }
        }
        let mut children = vec![Vec::new(); n];
        for (v, ps) in parents.iter().enumerate() {
            for &(p, _) in ps {
                children[p].push(v);
            }
        }
        WindowGraph {
            d,
            m,
            horizon,
            parents,
            children,
        }
    }

    /// Number of nodes, (H + 1)(d + m + 1).
    pub fn n(&self) -> usize {
        self.parents.len()
    }

    /// H.
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// The node of `v` (slice-major, inside a slice g_0.., a_0.., r), `None` outside the window.
    pub fn index(&self, v: Var) -> Option<usize> {
        let w = self.d + self.m + 1;
        if v.time < 0 || v.time as usize > self.horizon {
            return None;
        }
        let l = match v.node {
            Node::Latent(i) if i < self.d => i,
            Node::Action(k) if k < self.m => self.d + k,
            Node::Reward => self.d + self.m,
            _ => return None,
        };
        Some(v.time as usize * w + l)
    }

    /// The variable of node `i`.
    pub fn var(&self, i: usize) -> Var {
        let w = self.d + self.m + 1;
        let (t, l) = ((i / w) as i64, i % w);
        if l < self.d {
            Var::g(l, t)
        } else if l < self.d + self.m {
            Var::a(l - self.d, t)
        } else {
            Var::r(t)
        }
    }

    /// The nodes of `vars`.
    ///
    /// # Panics
    /// If a variable is outside the window.
    pub fn indices(&self, vars: &[Var]) -> Vec<usize> {
        vars.iter()
            .map(|&v| {
                self.index(v)
                    .unwrap_or_else(|| panic!("{v} is outside the window"))
            })
            .collect()
    }

    /// Whether u → v is an edge.
    pub fn has_edge(&self, u: usize, v: usize) -> bool {
        self.parents[v].iter().any(|&(p, _)| p == u)
    }

    /// Membership of An(z) (z included), by a search over parents.
    pub fn ancestors(&self, z: &[usize]) -> Vec<bool> {
        let mut mark = vec![false; self.n()];
        let mut stack: Vec<usize> = z.to_vec();
        while let Some(v) = stack.pop() {
            if mark[v] {
                continue;
            }
            mark[v] = true;
            stack.extend(self.parents[v].iter().map(|&(p, _)| p));
        }
        mark
    }

    /// Whether `path` (node by node) is a simple path of the graph, active given `z` by Pearl's
    /// definition: consecutive nodes adjacent, no node twice, every collider in An(z), every
    /// other interior node outside z, and the end points outside z.
    pub fn is_active_path(&self, path: &[usize], z: &[usize]) -> Result<(), String> {
        if path.len() < 2 {
            return Err(format!("a path needs two nodes, got {}", path.len()));
        }
        let mut seen = vec![false; self.n()];
        for &v in path {
            if std::mem::replace(&mut seen[v], true) {
                return Err(format!("{} occurs twice", self.var(v)));
            }
        }
        for w in path.windows(2) {
            if !self.has_edge(w[0], w[1]) && !self.has_edge(w[1], w[0]) {
                return Err(format!(
                    "{} and {} are not adjacent",
                    self.var(w[0]),
                    self.var(w[1])
                ));
            }
        }
        let an = self.ancestors(z);
        for e in [path[0], path[path.len() - 1]] {
            if z.contains(&e) {
                return Err(format!("end point {} is conditioned on", self.var(e)));
            }
        }
        for w in path.windows(3) {
            let collider = self.has_edge(w[0], w[1]) && self.has_edge(w[2], w[1]);
            if collider && !an[w[1]] {
                return Err(format!("collider {} is not in An(Z)", self.var(w[1])));
            }
            if !collider && z.contains(&w[1]) {
                return Err(format!("non-collider {} is conditioned on", self.var(w[1])));
            }
        }
        Ok(())
    }

    /// Every simple path from `x` to `y` that is active given `z` (Pearl's definition), found by
    /// a depth-first search that extends only active prefixes (whether a triple blocks depends
    /// on the triple alone). `Err(limit)` if more than `limit` prefixes would be explored.
    ///
    /// # Errors
    /// The search budget `limit` (prefixes) was exceeded.
    pub fn active_paths(
        &self,
        x: usize,
        y: usize,
        z: &[usize],
        limit: usize,
    ) -> Result<Vec<Vec<usize>>, usize> {
        let an = self.ancestors(z);
        let mut in_z = vec![false; self.n()];
        for &v in z {
            in_z[v] = true;
        }
        let mut on_path = vec![false; self.n()];
        let mut path = vec![x];
        on_path[x] = true;
        let mut out = Vec::new();
        let mut budget = limit;
        self.extend(
            y,
            &in_z,
            &an,
            &mut on_path,
            &mut path,
            &mut out,
            &mut budget,
        )?;
        Ok(out)
    }

    #[allow(clippy::too_many_arguments)]
    fn extend(
        &self,
        y: usize,
        in_z: &[bool],
        an: &[bool],
        on_path: &mut [bool],
        path: &mut Vec<usize>,
        out: &mut Vec<Vec<usize>>,
        budget: &mut usize,
    ) -> Result<(), usize> {
        if *budget == 0 {
            return Err(usize::MAX);
        }
        *budget -= 1;
        let v = *path.last().expect("non-empty");
        if v == y {
            out.push(path.clone());
            return Ok(());
        }
        let neighbours: Vec<usize> = self.parents[v]
            .iter()
            .map(|&(p, _)| p)
            .chain(self.children[v].iter().copied())
            .collect();
        for u in neighbours {
            if on_path[u] {
                continue;
            }
            if path.len() >= 2 {
                let prev = path[path.len() - 2];
                let collider = self.has_edge(prev, v) && self.has_edge(u, v);
                let open = if collider { an[v] } else { !in_z[v] };
                if !open {
                    continue;
                }
            }
            on_path[u] = true;
            path.push(u);
            let r = self.extend(y, in_z, an, on_path, path, out, budget);
            path.pop();
            on_path[u] = false;
            r?;
        }
        Ok(())
    }
}

/// A linear SEM over a [`WindowGraph`] with weights and noise variances uniform in F_p \ {0},
/// tied across slices (one weight per template edge, one variance per slice variable), and
/// its covariance Σ = L D Lᵀ, L = (I − W)⁻¹, over F_p (see the module docs).
#[derive(Debug, Clone)]
pub struct FieldSem {
    graph: WindowGraph,
    /// rows of L: L[v][u] = total effect of ε_u on v
    l: Vec<Vec<u64>>,
    noise: Vec<u64>,
    cache: std::cell::RefCell<std::collections::HashMap<(usize, usize), u64>>,
}

impl FieldSem {
    /// Draws the weights from `seed` and computes L (O(n · e)).
    pub fn new(graph: WindowGraph, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let w = graph.d + graph.m + 1;
        let mut draw = || rng.random_range(1..P);
        let mut keys: Vec<(usize, usize, usize)> = graph
            .parents
            .iter()
            .flat_map(|ps| ps.iter().map(|&(_, k)| k))
            .collect();
        keys.sort_unstable();
        keys.dedup();
        let weight: std::collections::BTreeMap<(usize, usize, usize), u64> =
            keys.into_iter().map(|k| (k, draw())).collect();
        let slice_noise: Vec<u64> = (0..w).map(|_| draw()).collect();
        let n = graph.n();
        let noise: Vec<u64> = (0..n).map(|v| slice_noise[v % w]).collect();
        // node order is topological: slices in order; inside a slice latents before actions
        // (policy edges g → a), the reward last
        let parents: Vec<Vec<(usize, u64)>> = graph
            .parents
            .iter()
            .map(|ps| ps.iter().map(|&(p, key)| (p, weight[&key])).collect())
            .collect();
        let l = effects(&parents);
        FieldSem {
            graph,
            l,
            noise,
            cache: Default::default(),
        }
    }

    /// A linear SEM on a DAG whose node order `0..n` is topological (`edges` (u, v) with
    /// u < v), with one weight per edge and one variance per node, uniform in F_p \ {0}.
    ///
    /// # Panics
    /// If an edge does not point forward.
    pub fn on_dag(n: usize, edges: &[(usize, usize)], seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut parents: Vec<Vec<(usize, u64)>> = vec![Vec::new(); n];
        let mut graph_parents = vec![Vec::new(); n];
        for &(u, v) in edges {
            assert!(u < v, "edge {u} → {v} does not follow the node order");
            parents[v].push((u, rng.random_range(1..P)));
            graph_parents[v].push((u, (v, u, 0)));
        }
        let noise: Vec<u64> = (0..n).map(|_| rng.random_range(1..P)).collect();
        let mut children = vec![Vec::new(); n];
        for &(u, v) in edges {
            children[u].push(v);
        }
        // a one-slice "window" whose nodes are the DAG's (variable names are not used)
        let graph = WindowGraph {
            d: n,
            m: 0,
            horizon: 0,
            parents: graph_parents,
            children,
        };
        FieldSem {
            l: effects(&parents),
            graph,
            noise,
            cache: Default::default(),
        }
    }

    /// The graph.
    pub fn graph(&self) -> &WindowGraph {
        &self.graph
    }

    /// Σ_{uv} over F_p (memoized).
    pub fn cov(&self, u: usize, v: usize) -> u64 {
        let key = (u.min(v), u.max(v));
        if let Some(&c) = self.cache.borrow().get(&key) {
            return c;
        }
        let (a, b) = (&self.l[u], &self.l[v]);
        let hi = u.min(v);
        let mut s = 0u64;
        for k in 0..=hi {
            if a[k] != 0 && b[k] != 0 {
                s = add(s, mul(mul(a[k], b[k]), self.noise[k]));
            }
        }
        self.cache.borrow_mut().insert(key, s);
        s
    }

    /// Whether ρ(x, y | Z) vanishes: det Σ[{x} ∪ Z, {y} ∪ Z] = 0 over F_p.
    ///
    /// # Panics
    /// If Σ_ZZ is singular over F_p (probability < 10⁻¹³, module docs) or the sets overlap.
    pub fn vanishes(&self, x: usize, y: usize, z: &[usize]) -> bool {
        assert!(
            x != y && !z.contains(&x) && !z.contains(&y),
            "overlapping query"
        );
        let zz: Vec<Vec<u64>> = z
            .iter()
            .map(|&a| z.iter().map(|&b| self.cov(a, b)).collect())
            .collect();
        assert!(
            z.is_empty() || det(zz) != 0,
            "Σ_ZZ singular over F_p (a false zero, probability < 1e-13)"
        );
        let rows: Vec<usize> = std::iter::once(x).chain(z.iter().copied()).collect();
        let cols: Vec<usize> = std::iter::once(y).chain(z.iter().copied()).collect();
        let m: Vec<Vec<u64>> = rows
            .iter()
            .map(|&a| cols.iter().map(|&b| self.cov(a, b)).collect())
            .collect();
        det(m) == 0
    }

    /// Whether X ⟂ Y | Z in the Gaussian model: every σ_{xy·Z} (x ∈ X, y ∈ Y) vanishes, i.e.
    /// the cross block of the conditional covariance is 0.
    ///
    /// # Panics
    /// As [`Self::vanishes`].
    pub fn vanishes_sets(&self, x: &[usize], y: &[usize], z: &[usize]) -> bool {
        x.iter().all(|&a| y.iter().all(|&b| self.vanishes(a, b, z)))
    }

    /// [`Self::vanishes`] for sets of [`Var`] with X = {x}, Y = {y}.
    ///
    /// # Panics
    /// As [`Self::vanishes`], or a variable outside the window.
    pub fn vanishes_vars(&self, x: Var, y: Var, z: &[Var]) -> bool {
        let g = &self.graph;
        self.vanishes(g.indices(&[x])[0], g.indices(&[y])[0], &g.indices(z))
    }
}

/// Rows of L = (I − W)⁻¹ for a DAG in topological node order, `parents[v]` = (parent, weight):
/// L[v] = e_v + Σ_p w_vp L[p], so L[v][u] is the total effect of ε_u on v. O(n · e).
fn effects(parents: &[Vec<(usize, u64)>]) -> Vec<Vec<u64>> {
    let n = parents.len();
    let mut l: Vec<Vec<u64>> = Vec::with_capacity(n);
    for (v, ps) in parents.iter().enumerate() {
        let mut row = vec![0u64; n];
        row[v] = 1;
        for &(p, wv) in ps {
            assert!(p < v, "node order must be topological");
            for (u, &x) in l[p].iter().enumerate().take(p + 1) {
                if x != 0 {
                    row[u] = add(row[u], mul(wv, x));
                }
            }
        }
        l.push(row);
    }
    l
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn field_arithmetic() {
        assert_eq!(mul(P - 1, P - 1), 1);
        assert_eq!(mul(inv(12345), 12345), 1);
        assert_eq!(add(P - 1, 1), 0);
        assert_eq!(sub(0, 1), P - 1);
        assert_eq!(det(vec![vec![2, 3], vec![4, 6]]), 0);
        assert_eq!(det(vec![vec![0, 1], vec![1, 0]]), P - 1);
        assert_eq!(det(vec![vec![2, 1], vec![1, 3]]), 5);
    }

    #[test]
    fn e1_chain_is_open_given_g_min_and_closed_given_s_t() {
        // g0 → r, r → g0, g0 → g1 (docs/THEORY.md, E1)
        let mut m = Masks::empty(2, 0).unwrap();
        m.set_g_to_r(0, true).unwrap();
        m.set_r_to_g(0, true).unwrap();
        m.set_g_to_g(1, 0, true).unwrap();
        let sem = FieldSem::new(WindowGraph::new(&m, 6, true), 1);
        assert!(!sem.vanishes_vars(Var::g(1, 3), Var::r(5), &[Var::g(0, 3)]));
        assert!(sem.vanishes_vars(Var::g(1, 3), Var::r(5), &[Var::g(0, 3), Var::r(3)]));
        let g = sem.graph();
        let paths = g
            .active_paths(
                g.indices(&[Var::g(1, 3)])[0],
                g.indices(&[Var::r(5)])[0],
                &g.indices(&[Var::g(0, 3)]),
                10_000,
            )
            .unwrap();
        // g1@3 ← g0@2 → r@3 → g0@4 → r@5 is the only active path
        assert_eq!(paths.len(), 1);
        let vars: Vec<Var> = paths[0].iter().map(|&i| g.var(i)).collect();
        assert_eq!(
            vars,
            [
                Var::g(1, 3),
                Var::g(0, 2),
                Var::r(3),
                Var::g(0, 4),
                Var::r(5)
            ]
        );
    }
}
