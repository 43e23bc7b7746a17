//! **Theorem 1 and E1 at the sample level, and Theorem 2 on the generator's data.**
//!
//! 1. *Sufficiency in samples.* On generic linear-Gaussian SEMs (seeded proptest draws), a
//!    non-minimal g_{j,t} against r_{t+k} given S_t is a true null (corrected Theorem 1), so
//!    Fisher-z on simulated trajectories rejects it at its size. The size is not guessed: for
//!    a Gaussian null the sample partial correlation r given q variables satisfies
//!    r √ν / √(1 − r²) ~ t_ν, ν = n − q − 2 (Anderson 2003, Thm 4.3.5), so Fisher-z's
//!    rejection region |atanh r| √(n − q − 3) > z_{1−α/2} has the exact probability
//!    p(n, q) = 2 (1 − F_{t_ν}(t_c)), t_c = r_c √ν / √(1 − r_c²), r_c = tanh(z_{1−α/2} / √(n − q − 3)).
//!    The trials' rejections (each its own q) are a Poisson-binomial count; the property is
//!    that the count lies in its central 99.9% band, computed exactly by convolution.
//! 2. *E1 in samples.* On the E1 instance (g0 → r 0.8, r → g0 0.6, g0 → g1 0.7, unit
//!    noises) the paper's conditioning set g^min_t leaves g_{1,t} dependent on r_{t+2}: the
//!    stationary population partial correlation ρ (the crate's window covariance) predicts
//!    Fisher-z's rejection rate P(|N(μ, 1)| > z_{1−α/2}), μ = √(n − 4) · atanh ρ (Fisher's
//!    approximation; its error is bounded by the derived slack of `e1_slack`). The observed count lies in
//!    the 99.9% binomial band around the prediction widened by that slack; and given the
//!    corrected S_t = {g0, r}_t the same query rejects at the size, as in (1).
//! 3. *FullCI consistency on the generator's data, with behavior policies.* On datasets of
//!    `adacred_synthetic::Generator` (linear mechanism, reward feedback, policy edges
//!    g_{j,t} → a_{k,t} from a linear-feedback behavior policy), Fisher-z FullCI (Holm,
//!    α = 10⁻³) has an SHD non-increasing in n over 300, 3k, 200k transitions, and recovers
//!    every block exactly at 200k.
//!
//! Rows are independent episodes simulated here (burn-in from 0, then the window), so the
//! i.i.d. assumption of the tests holds; every seed is fixed.

use adacred_causal::population::{WindowCovariance, WindowStart};
use adacred_causal::recover::{FullCiParams, compare_masks, full_ci};
use adacred_causal::{
    CiTest, FisherZ, LaggedData, LinearGaussianSem, LinearGaussianSemData, Var, g_min_mask,
    sufficient_set,
};
use adacred_proofs_tests::coverage::Coverage;
use adacred_proofs_tests::strategies::{Feedback, MaskSpace, SemCase, config, sems};
use adacred_synthetic::{
    Generator, GeneratorConfig, MechanismKind, PolicySpec, StructureSource, StructureSpec,
};
use proptest::strategy::{Strategy, ValueTree};
use proptest::test_runner::TestRunner;
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use statrs::distribution::{Binomial, ContinuousCDF, DiscreteCDF, Normal, StudentsT};

const ALPHA: f64 = 0.05;

/// Simulates `n` independent windows of `sem` (exogenous N(0, 1) actions, burn-in `burn`
/// steps from 0) and returns the values of `vars` (times relative to the window's slice 0,
/// which follows the burn-in) as lagged data whose columns are `as_cols` (the lagged view
/// names two slices, -1 and 0: a query g_{j,t} ⟂ r_{t+k} | S_t is written with slice t as -1
/// and r_{t+k} as r@0).
fn simulate(
    sem: &LinearGaussianSem,
    vars: &[Var],
    as_cols: &[Var],
    n: usize,
    burn: usize,
    seed: u64,
) -> LaggedData {
    let (d, m) = (sem.d(), sem.m());
    let (wgg, wag, wrg, wgr, war) = (
        sem.g_to_g(),
        sem.a_to_g(),
        sem.r_to_g(),
        sem.g_to_r(),
        sem.a_to_r(),
    );
    let (sg, sr) = (sem.noise_g().map(f64::sqrt), sem.noise_r().sqrt());
    let last = vars.iter().map(|v| v.time).max().expect("non-empty") as usize;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut z = || -> f64 { StandardNormal.sample(&mut rng) };
    let mut cols: Vec<Vec<f64>> = vec![Vec::with_capacity(n); vars.len()];
    let mut window: Vec<(Vec<f64>, Vec<f64>, f64)> = Vec::with_capacity(last + 1);
    for _ in 0..n {
        let (mut g, mut a, mut r) = (vec![0.0; d], vec![0.0; m], 0.0f64);
        window.clear();
        for step in 0..burn + last + 1 {
            let ng: Vec<f64> = (0..d)
                .map(|i| {
                    (0..d).map(|j| wgg[(i, j)] * g[j]).sum::<f64>()
                        + (0..m).map(|k| wag[(i, k)] * a[k]).sum::<f64>()
                        + wrg[i] * r
                        + sg[i] * z()
                })
                .collect();
            let nr = (0..d).map(|j| wgr[j] * g[j]).sum::<f64>()
                + (0..m).map(|k| war[k] * a[k]).sum::<f64>()
                + sr * z();
            g = ng;
            r = nr;
            a = (0..m).map(|_| z()).collect();
            if step >= burn {
                window.push((g.clone(), a.clone(), r));
            }
        }
        for (c, v) in cols.iter_mut().zip(vars) {
            let (gs, as_, rs) = &window[v.time as usize];
            c.push(match v.node {
                adacred_causal::Node::Latent(i) => gs[i],
                adacred_causal::Node::Action(k) => as_[k],
                adacred_causal::Node::Reward => *rs,
            });
        }
    }
    LaggedData::new(as_cols.to_vec(), cols.concat(), vec![0; n], d, m, None)
        .expect("finite simulated columns")
}

/// Exact size of Fisher-z at level α for a Gaussian null with q conditioning variables and n
/// rows (module docs, item 1).
fn fisher_z_size(n: usize, q: usize, alpha: f64) -> f64 {
    let zc = Normal::standard().inverse_cdf(1.0 - alpha / 2.0);
    let rc = (zc / ((n - q - 3) as f64).sqrt()).tanh();
    let nu = (n - q - 2) as f64;
    let tc = rc * nu.sqrt() / (1.0 - rc * rc).sqrt();
    let t = StudentsT::new(0.0, 1.0, nu).expect("ν > 0");
    2.0 * (1.0 - t.cdf(tc))
}

/// Central 99.9% band [q(0.0005), q(0.9995)] of a sum of independent Bernoulli(p_i) (exact
/// distribution by convolution).
fn poisson_binomial_band(ps: &[f64]) -> (usize, usize) {
    let mut dist = vec![1.0f64];
    for &p in ps {
        let mut next = vec![0.0; dist.len() + 1];
        for (k, &w) in dist.iter().enumerate() {
            next[k] += w * (1.0 - p);
            next[k + 1] += w * p;
        }
        dist = next;
    }
    let mut acc = 0.0;
    let (mut lo, mut hi) = (None, None);
    for (k, &w) in dist.iter().enumerate() {
        acc += w;
        if lo.is_none() && acc >= 0.0005 {
            lo = Some(k);
        }
        if hi.is_none() && acc >= 0.9995 {
            hi = Some(k);
        }
    }
    (lo.expect("total mass 1"), hi.expect("total mass 1"))
}

/// Rows per trial and trials per case of the null property.
const NULL_N: usize = 200;
const NULL_TRIALS: u64 = 60;

#[test]
fn fisher_z_rejects_sufficiency_nulls_at_their_exact_size() {
    let cov = Coverage::new("sample-level sufficiency nulls");
    // seeded proptest draws (no shrinking needed: each case is a fixed SEM)
    // every other case has reward feedback into g^min, so r_t ∈ S_t
    let space = MaskSpace::default().d(2..=5).m(0..=1);
    let strats = [
        sems(space.clone()).boxed(),
        sems(space.feedback(Feedback::IntoGMin)).boxed(),
    ];
    let mut runner = TestRunner::new(config(64));
    let (mut sizes, mut rejections) = (Vec::new(), 0usize);
    let mut cases = 0;
    let mut draws = 0usize;
    while cases < 12 {
        draws += 1;
        let c: SemCase = strats[draws % 2]
            .new_tree(&mut runner)
            .expect("the strategy draws")
            .current();
        let s = &c.structure;
        let gm = g_min_mask(s);
        let Some(j) = (0..s.d()).find(|&j| !gm[j]) else {
            cov.hit("no non-minimal latent (drawn again)");
            continue;
        };
        cases += 1;
        cov.case();
        let k = 1 + cases % 3;
        let ss = sufficient_set(s);
        let mut vars = vec![Var::g(j, 0), Var::r(k as i64)];
        vars.extend(ss.latents.iter().map(|&i| Var::g(i, 0)));
        if ss.reward {
            vars.push(Var::r(0));
            cov.hit("r_t in S_t");
        }
        // the lagged view's names: slice t as -1, r_{t+k} as r@0
        let cols: Vec<Var> = vars
            .iter()
            .map(|v| {
                if v.time == 0 {
                    v.shifted(-1)
                } else {
                    Var::r(0)
                }
            })
            .collect();
        let z = &cols[2..];
        cov.hit_if("S_t empty", z.is_empty());
        for trial in 0..NULL_TRIALS {
            let data = simulate(
                &c.sem,
                &vars,
                &cols,
                NULL_N,
                30,
                1_000 * cases as u64 + trial,
            );
            let p = FisherZ::new(&data)
                .unwrap()
                .test(cols[0], cols[1], z)
                .unwrap()
                .p_value;
            rejections += (p <= ALPHA) as usize;
            sizes.push(fisher_z_size(NULL_N, z.len(), ALPHA));
        }
    }
    let (lo, hi) = poisson_binomial_band(&sizes);
    println!(
        "sufficiency nulls: {rejections} rejections in {} trials (band [{lo}, {hi}])",
        sizes.len()
    );
    assert!(
        (lo..=hi).contains(&rejections),
        "{rejections} ∉ [{lo}, {hi}]"
    );
    cov.require(&[("r_t in S_t", 0.3)]);
    cov.at_most("no non-minimal latent (drawn again)", 64);
}

fn e1_sem() -> LinearGaussianSem {
    LinearGaussianSem::new(LinearGaussianSemData {
        g_to_g: vec![vec![0.0, 0.0], vec![0.7, 0.0]],
        a_to_g: vec![vec![]; 2],
        r_to_g: vec![0.6, 0.0],
        g_to_r: vec![0.8, 0.0],
        a_to_r: vec![],
        noise_g: vec![1.0, 1.0],
        noise_r: 1.0,
        action_cov: None,
    })
    .expect("a stable SEM")
}

/// Trials and rows of the E1 rate property.
const E1_TRIALS: u64 = 400;

/// Slack added to each side of the E1 band for Fisher's normal approximation under the
/// alternative, derived in the test: the leading error is the bias ρ/(2(n − 1)) of atanh r,
/// which moves μ by b = √(n − 4) · |ρ| / (2(n − 1)) and the rate by at most φ(0) · b; the
/// slack is twice that plus 1/n for the O(1/n) error of the variance 1/(n − 4) (at n = 69:
/// b = 0.014, slack 0.026).
fn e1_slack(n: usize, rho: f64) -> f64 {
    let b = ((n - 4) as f64).sqrt() * rho.abs() / (2.0 * (n - 1) as f64);
    2.0 * b / (2.0 * std::f64::consts::PI).sqrt() + 1.0 / n as f64
}

#[test]
fn the_paper_form_rejects_on_the_e1_instance_at_the_predicted_rate() {
    let sem = e1_sem();
    let t = 2i64;
    let (x, y) = (Var::g(1, t), Var::r(t + 2));
    let paper = [Var::g(0, t)];
    let corrected = [Var::g(0, t), Var::r(t)];
    let win = WindowCovariance::new(&sem, 4, WindowStart::Stationary).unwrap();
    let rho = win.partial_correlation(x, y, &paper).unwrap();
    let rho_c = win.partial_correlation(x, y, &corrected).unwrap();
    assert!(rho_c.abs() < 1e-12, "corrected S_t: ρ = {rho_c}");
    // n so that the predicted power is near 1/2 (where a rate is most informative)
    let zc = Normal::standard().inverse_cdf(1.0 - ALPHA / 2.0);
    let n = ((zc / rho.atanh()).powi(2) + 4.0).round() as usize;
    let mu = ((n - 4) as f64).sqrt() * rho.atanh().abs();
    let nz = Normal::standard();
    let predicted = nz.cdf(mu - zc) + nz.cdf(-mu - zc);
    let vars = vec![x, y, Var::g(0, t), Var::r(t)];
    // lagged-view names: slice t as -1, r_{t+2} as r@0
    let cols = [Var::g(1, -1), Var::r(0), Var::g(0, -1), Var::r(-1)];
    let (mut paper_rej, mut corrected_rej) = (0u64, 0u64);
    for trial in 0..E1_TRIALS {
        let data = simulate(&sem, &vars, &cols, n, 40, 77_000 + trial);
        let fz = FisherZ::new(&data).unwrap();
        let p_paper = fz.test(cols[0], cols[1], &cols[2..3]).unwrap().p_value;
        let p_corrected = fz.test(cols[0], cols[1], &cols[2..]).unwrap().p_value;
        paper_rej += (p_paper <= ALPHA) as u64;
        corrected_rej += (p_corrected <= ALPHA) as u64;
    }
    let band = |p: f64| {
        let b = Binomial::new(p.clamp(0.0, 1.0), E1_TRIALS).unwrap();
        (b.inverse_cdf(0.0005), b.inverse_cdf(0.9995))
    };
    let slack = e1_slack(n, rho);
    let (lo, _) = band(predicted - slack);
    let (_, hi) = band(predicted + slack);
    println!(
        "E1: ρ = {rho:.4}, n = {n}, predicted rate {predicted:.3} ± {slack:.3}: paper form \
         rejected {paper_rej}/{E1_TRIALS} (band [{lo}, {hi}]), corrected {corrected_rej}/{E1_TRIALS}"
    );
    assert!((lo..=hi).contains(&paper_rej), "{paper_rej} ∉ [{lo}, {hi}]");
    let size = fisher_z_size(n, 2, ALPHA);
    let (clo, chi) = band(size);
    assert!(
        (clo..=chi).contains(&corrected_rej),
        "corrected: {corrected_rej} ∉ [{clo}, {chi}] (size {size:.4})"
    );
}

/// A generator config: d = 5 latents (2 distractors), 2 action dims, reward feedback,
/// `policy` edges from a linear-feedback behavior policy, `episodes` × 101 rows.
fn generator_config(seed: u64, policy: usize, episodes: usize) -> GeneratorConfig {
    let mut cfg = GeneratorConfig {
        seed,
        ..Default::default()
    };
    cfg.structure = StructureSource::Sampled(StructureSpec {
        d: 5,
        m: 2,
        n_distractors: 2,
        n_reward_parents: 2,
        n_r_to_g: 1,
        n_policy_edges: policy,
        density_gg: 0.2,
        ..Default::default()
    });
    cfg.mechanism.kind = MechanismKind::Linear;
    // weak edges, so 2k transitions miss some (the monotonicity is exercised) while the
    // feedback loop stays stable
    cfg.mechanism.weight_range = [0.15, 0.5];
    cfg.mechanism.spectral_radius = Some(0.7);
    cfg.reward.weight_range = [0.15, 0.5];
    if policy > 0 {
        cfg.policy = PolicySpec::LinearFeedback {
            gain_range: [0.3, 0.6],
            noise_scale: 1.0,
        };
    }
    cfg.episodes.n_episodes = episodes;
    cfg.episodes.horizon = 101;
    cfg.episodes.burn_in = 50;
    cfg
}

#[test]
fn fisher_z_fullci_recovers_the_generators_masks_under_behavior_policies() {
    let cov = Coverage::new("FullCI on generator data");
    let params = FullCiParams {
        alpha: 1e-3,
        ..Default::default()
    };
    for (seed, policy) in [(1u64, 3usize), (2, 4), (3, 2), (4, 0)] {
        cov.case();
        let mut shd = Vec::new();
        // 300, 3k and 200k transitions
        for episodes in [3usize, 30, 2000] {
            let g = Generator::new(&generator_config(seed, policy, episodes)).unwrap();
            let truth = g.masks().clone();
            let data = g.generate().unwrap().lagged().unwrap();
            let fz = FisherZ::new(&data).unwrap();
            let rec = full_ci(&fz, truth.d(), truth.m(), &params).unwrap();
            let m = compare_masks(&truth, &rec.masks).unwrap();
            shd.push(m.shd);
            if episodes == 2000 {
                assert!(
                    m.exact,
                    "seed {seed}: shd {} at {} transitions\ntruth\n{truth}\nestimate\n{}",
                    m.shd,
                    data.n(),
                    rec.masks
                );
                let reads = (0..truth.m()).any(|k| (0..truth.d()).any(|j| truth.policy(k, j)));
                cov.hit_if("policy edges", reads);
                cov.hit_if("policy reads a distractor", {
                    let gm = g_min_mask(&truth);
                    (0..truth.m()).any(|k| (0..truth.d()).any(|j| truth.policy(k, j) && !gm[j]))
                });
                cov.hit_if("reward feedback", truth.has_reward_feedback());
            }
        }
        println!("generator seed {seed}, {policy} policy edges: SHD {shd:?} at 300, 3k, 200k");
        assert!(shd[0] >= shd[1] && shd[1] >= shd[2], "{shd:?}");
        cov.hit_if("errors at 300", shd[0] > 0);
    }
    cov.require(&[
        ("policy edges", 0.75),
        ("policy reads a distractor", 0.25),
        ("reward feedback", 1.0),
        ("errors at 300", 0.5),
    ]);
}
