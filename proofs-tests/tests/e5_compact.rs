//! **Erratum E5 — compact ≠ minimal** (paper §3.1 "Causal Graph Pruning": g_{i,t} is compact
//! if c^{g→o} = 1 or c^{g→r} = 1 or c^{g→g_j} = 1 for some j ≠ i). g^min ⊆ compact set on every
//! structure, even with no observation edges; the inclusion is strict on generated cases
//! (a latent feeding only a non-reward latent), and every compact non-minimal latent is
//! d-separated from all future reward given S_t (by Bayes-ball and by the field oracle of
//! `adacred_proofs_tests::exact`); the compact set is checked against its definition.

use adacred_causal::graph::Unrolled;
use adacred_causal::{Var, compact_set, default_horizon, g_min, g_min_mask, sufficient_set};
use adacred_proofs_tests::coverage::Coverage;
use adacred_proofs_tests::exact::{FieldSem, WindowGraph};
use adacred_proofs_tests::strategies::{MaskSpace, config, describe, masks};
use proptest::prelude::*;
use proptest::test_runner::{TestError, TestRunner};

fn fail(e: impl std::fmt::Display) -> TestCaseError {
    TestCaseError::fail(e.to_string())
}

#[test]
fn g_min_is_inside_the_compact_set() {
    for space in [
        MaskSpace::default(),
        MaskSpace::default().without_observations(),
    ] {
        let cov = Coverage::new("E5, inclusion");
        let mut runner = TestRunner::new(config(512));
        runner
            .run(&masks(space), |s| {
                cov.case();
                let c = compact_set(&s);
                // the definition, recomputed here: c_go[i] or c_gr[i] or C_gg[j][i] for j ≠ i
                let def: Vec<usize> = (0..s.d())
                    .filter(|&i| {
                        s.g_to_o(i) || s.g_to_r(i) || (0..s.d()).any(|j| j != i && s.g_to_g(j, i))
                    })
                    .collect();
                prop_assert_eq!(&c, &def);
                let gm = g_min(&s);
                for &i in &gm {
                    prop_assert!(c.contains(&i), "g{i} ∈ g^min not compact");
                    // a g^min latent whose only compact reason is its g→g edge to another
                    // latent (no reward edge, no observation edge)
                    cov.hit_if(
                        "g^min latent compact only through g→g",
                        !s.g_to_r(i) && !s.g_to_o(i),
                    );
                }
                cov.hit_if("strict", c.len() > gm.len());
                cov.hit_if("g^min non-empty", !gm.is_empty());
                Ok(())
            })
            .unwrap_or_else(|e| panic!("{e}"));
        cov.require(&[
            ("g^min latent compact only through g→g", 0.1),
            ("strict", 0.1),
            ("g^min non-empty", 0.4),
        ]);
    }
}

#[test]
fn compact_non_minimal_latents_are_irrelevant_for_reward() {
    let cov = Coverage::new("E5, irrelevance");
    let mut runner = TestRunner::new(config(128));
    runner
        .run(&masks(MaskSpace::default().without_observations()), |s| {
            cov.case();
            let gm = g_min_mask(&s);
            let h = default_horizon(&s);
            let t = (h / 2) as i64;
            let ss = sufficient_set(&s);
            let mut st: Vec<Var> = ss.latents.iter().map(|&l| Var::g(l, t)).collect();
            if ss.reward {
                st.push(Var::r(t));
            }
            let future: Vec<Var> = (t + 1..=h as i64).map(Var::r).collect();
            let u = Unrolled::new(&s, h).map_err(fail)?;
            let field = FieldSem::new(WindowGraph::new(&s, h, true), s.d() as u64);
            let g = field.graph();
            for j in compact_set(&s).into_iter().filter(|&j| !gm[j]) {
                let r = u.d_separated(&[Var::g(j, t)], &future, &st).map_err(fail)?;
                prop_assert!(r.separated, "compact g{j} reaches future reward");
                // and in the field oracle: no partial covariance with any future reward
                prop_assert!(field.vanishes_sets(
                    &g.indices(&[Var::g(j, t)]),
                    &g.indices(&future),
                    &g.indices(&st)
                ));
                cov.hit("compact non-minimal latent");
                // without S_t it is connected to the future reward only when it has some path
                let free = u.d_separated(&[Var::g(j, t)], &future, &[]).map_err(fail)?;
                cov.hit_if("connected without S_t", !free.separated);
            }
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
    cov.require(&[
        ("compact non-minimal latent", 0.2),
        ("connected without S_t", 0.05),
    ]);
}

#[test]
fn strict_on_generated_cases() {
    // search "compact = g^min" (observation edges aside, some reward parent) and shrink
    let mut runner = TestRunner::new(config(64));
    let space = MaskSpace::default().m(0..=0).without_observations();
    let result = runner.run(&masks(space), |s| {
        if (0..s.d()).any(|i| s.g_to_r(i)) {
            prop_assert_eq!(compact_set(&s), g_min(&s));
        }
        Ok(())
    });
    let s = match result {
        Err(TestError::Fail(_, s)) => s,
        other => panic!("expected a strict case: {other:?}"),
    };
    println!(
        "E5 shrunk: {} — g^min {:?}, compact {:?}",
        describe(&s),
        g_min(&s),
        compact_set(&s)
    );
    // minimal: one reward edge and one g→g edge (shrinking turns edges off but does not
    // relabel latents, so d may stay above 3)
    assert_eq!(s.n_edges(), 2, "{s:?}");
    assert!(compact_set(&s).len() > g_min(&s).len());
}
