//! `adacred generate`: write a synthetic dataset directory.

use std::path::PathBuf;

use adacred_synthetic::{
    ActionSpec, Generator, GeneratorConfig, InitialState, MechanismKind, NoiseFamily,
    ObservationSpec, PolicySpec, RewardFamily, StructureSource, TrajectoryFormat,
};
use anyhow::bail;
use clap::{Args, ValueEnum};

/// Generate a synthetic latent-MDP dataset with known masks.
///
/// Starts from `--config FILE` (or the embedded default, see `--print-default-config`), applies
/// the flags given, and writes config.json, masks.json, weights.json, trajectories.csv and/or
/// trajectories.npy (+ trajectories.columns.json; `--format`), episodes.json and, for patch or
/// mixing observations, observations.npy/json into DIR. Same config + seed ⇒ byte-identical
/// files.
#[derive(Debug, Args)]
#[command(after_help = "Examples:
  adacred generate --seed 1 --out data/ex1
  adacred generate --mechanism nonlinear-additive --noise student-t --dof 4 --spectral-radius 0.9 --seed 2 --out data/nl
  adacred generate --d 50 --m 2 --distractors 10 --episodes 10000 --horizon 100 --seed 3 --out data/big --stream
  adacred generate --d 1000 --m 2 --distractors 10 --density-gg 0.01 --episodes 10000 --horizon 101 --stream --format npy --out data/d1000
  adacred generate --reward quadratic --policy lqr --seed 2 --out data/lqr
  adacred generate --print-default-config > my.json && adacred generate --config my.json --out data/mine")]
pub struct GenerateArgs {
    /// Print the default config as JSON and exit.
    #[arg(long)]
    pub print_default_config: bool,
    /// Start from this config file (JSON, or TOML for `.toml`) instead of the default.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Master seed (overrides the config's `seed`).
    #[arg(long, value_name = "S")]
    pub seed: Option<u64>,
    /// Replace the dataset in a non-empty --out: only files adacred writes are replaced or
    /// removed; other files are kept.
    #[arg(long)]
    pub force: bool,
    /// Run even when the estimated setup work exceeds the limit (see `--help`).
    #[arg(long)]
    pub no_cost_limit: bool,
    /// Output directory (created if missing; must be empty unless --force).
    #[arg(
        long,
        value_name = "DIR",
        required_unless_present = "print_default_config"
    )]
    pub out: Option<PathBuf>,
    /// Stream episodes to disk (constant memory) instead of holding the dataset.
    #[arg(long)]
    pub stream: bool,
    /// Trajectory files to write: `csv` (trajectories.csv), `npy` (trajectories.npy +
    /// trajectories.columns.json, 8 bytes a value, ≈ 40 % of the CSV) or `both`. Every reader
    /// takes a directory with either one.
    #[arg(long, value_enum, ignore_case = true, default_value_t = Format::Both)]
    pub format: Format,
    /// Explicit masks (masks.json schema) instead of the structure sampler.
    #[arg(long, value_name = "FILE")]
    pub masks: Option<PathBuf>,
    /// Sampler: number of latents d.
    #[arg(long)]
    pub d: Option<usize>,
    /// Sampler: number of action dimensions m.
    #[arg(long)]
    pub m: Option<usize>,
    /// Sampler: number of distractor latents (no path to reward).
    #[arg(long)]
    pub distractors: Option<usize>,
    /// Sampler: number of latents with a g→r edge.
    #[arg(long)]
    pub reward_parents: Option<usize>,
    /// Sampler: probability of each extra g→g edge.
    #[arg(long)]
    pub density_gg: Option<f64>,
    /// Sampler: number of r→g edges.
    #[arg(long)]
    pub r_to_g: Option<usize>,
    /// Sampler: number of behavior-policy edges (needs --policy linear-feedback).
    #[arg(long)]
    pub policy_edges: Option<usize>,
    /// Mechanism family.
    #[arg(long, value_enum, ignore_case = true)]
    pub mechanism: Option<Mechanism>,
    /// Noise family.
    #[arg(long, value_enum, ignore_case = true)]
    pub noise: Option<Noise>,
    /// Target spectral radius ρ of the g→g block (|W| for nonlinear mechanisms): the drawn
    /// weights are rescaled to it (`mechanism.spectral_radius`, default 0.8). A number in
    /// (0, 1), or `none` to keep the drawn weights (they must still be stable).
    #[arg(long, value_name = "RHO", value_parser = spectral_radius, allow_negative_numbers = true)]
    pub spectral_radius: Option<SpectralRadius>,
    /// Degrees of freedom of Student-t noise.
    #[arg(long, default_value_t = 5.0)]
    pub dof: f64,
    /// Standard deviation of the latent noise.
    #[arg(long)]
    pub noise_scale: Option<f64>,
    /// Reward family.
    #[arg(long, value_enum, ignore_case = true)]
    pub reward: Option<Reward>,
    /// Behavior policy.
    #[arg(long, value_enum, ignore_case = true)]
    pub policy: Option<Policy>,
    /// Discrete actions with K levels (needs m = 1).
    #[arg(long, value_name = "K")]
    pub discrete: Option<usize>,
    /// Observation model.
    #[arg(long, value_enum, ignore_case = true)]
    pub observation: Option<Observation>,
    /// Token size of patch observations (or output size of linear mixing).
    #[arg(long, default_value_t = 8)]
    pub patch_dim: usize,
    /// Number of pure-noise distractor patches.
    #[arg(long, default_value_t = 0)]
    pub distractor_patches: usize,
    /// Number of episodes N.
    #[arg(long)]
    pub episodes: Option<usize>,
    /// Rows per episode T.
    #[arg(long)]
    pub horizon: Option<usize>,
    /// Burn-in steps discarded before row 0.
    #[arg(long)]
    pub burn_in: Option<usize>,
    /// Start episodes from the stationary distribution (linear-Gaussian models).
    #[arg(long)]
    pub stationary: bool,
}

/// The value of `--spectral-radius`: a target ρ, or `none` (keep the drawn weights).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpectralRadius(pub Option<f64>);

/// clap value parser of `--spectral-radius`: a number strictly between 0 and 1, or `none`, so a
/// bad value is reported with the flag's name.
fn spectral_radius(s: &str) -> Result<SpectralRadius, String> {
    let t = s.trim();
    if t.eq_ignore_ascii_case("none") || t.eq_ignore_ascii_case("null") {
        return Ok(SpectralRadius(None));
    }
    let x: f64 = t
        .parse()
        .map_err(|_| format!("`{s}` is not a number (a radius in (0, 1), or `none`)"))?;
    if x > 0.0 && x < 1.0 {
        Ok(SpectralRadius(Some(x)))
    } else {
        Err(format!(
            "{x} is outside (0, 1): the g→g block is rescaled to this spectral radius, which \
             must be below 1 for stable dynamics (e.g. 0.9), or `none` to keep the drawn weights"
        ))
    }
}

/// Trajectory file formats (`--format`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Format {
    /// trajectories.csv only.
    Csv,
    /// trajectories.npy (+ .columns.json) only.
    Npy,
    /// Both files.
    Both,
}

impl From<Format> for TrajectoryFormat {
    fn from(f: Format) -> Self {
        match f {
            Format::Csv => TrajectoryFormat::Csv,
            Format::Npy => TrajectoryFormat::Npy,
            Format::Both => TrajectoryFormat::Both,
        }
    }
}

/// Mechanism families.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum Mechanism {
    /// Linear-Gaussian.
    Linear,
    /// Nonlinear additive (tanh / sin / even per edge).
    #[value(alias = "nonlinear_additive", alias = "nonlinearadditive")]
    NonlinearAdditive,
}
/// Noise families.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum Noise {
    /// Normal.
    Gaussian,
    /// Laplace.
    Laplace,
    /// Student-t (--dof).
    #[value(alias = "student_t", alias = "studentt")]
    StudentT,
    /// Uniform.
    Uniform,
}
/// Reward families.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum Reward {
    /// Linear.
    Linear,
    /// LQR-style quadratic cost.
    Quadratic,
    /// Nonlinear.
    Nonlinear,
}
/// Behavior policies.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum Policy {
    /// Exogenous Gaussian actions.
    Exogenous,
    /// Linear feedback on the policy-edge latents.
    #[value(alias = "linear_feedback", alias = "linearfeedback")]
    LinearFeedback,
    /// LQR-optimal policy plus noise.
    Lqr,
    /// 40% random / 30% medium / 30% expert episodes.
    Mixture,
}
/// Observation models.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum Observation {
    /// o = rendered latents.
    Identity,
    /// One token per rendered latent (+ distractor patches).
    Patches,
    /// Linear mixing.
    #[value(alias = "linear_mixing", alias = "linearmixing")]
    LinearMixing,
}

/// The config this invocation describes: file or default, then the flags.
///
/// # Errors
/// Unreadable / invalid config or masks file; structure flags with explicit masks.
pub fn build_config(args: &GenerateArgs) -> anyhow::Result<GeneratorConfig> {
    let mut cfg = match &args.config {
        Some(p) => GeneratorConfig::from_file(p)?,
        None => GeneratorConfig::default(),
    };
    if let Some(s) = args.seed {
        cfg.seed = s;
    }
    if let Some(p) = &args.masks {
        cfg.structure = StructureSource::File { path: p.clone() };
    }
    let sampler_flags = args.d.is_some()
        || args.m.is_some()
        || args.distractors.is_some()
        || args.reward_parents.is_some()
        || args.density_gg.is_some()
        || args.r_to_g.is_some()
        || args.policy_edges.is_some();
    match &mut cfg.structure {
        StructureSource::Sampled(s) => {
            if let Some(d) = args.d {
                s.d = d;
            }
            if let Some(m) = args.m {
                s.m = m;
            }
            if let Some(x) = args.distractors {
                s.n_distractors = x;
            }
            if let Some(x) = args.reward_parents {
                s.n_reward_parents = x;
            }
            if let Some(x) = args.density_gg {
                s.density_gg = x;
            }
            if let Some(x) = args.r_to_g {
                s.n_r_to_g = x;
            }
            if let Some(x) = args.policy_edges {
                s.n_policy_edges = x;
            }
        }
        _ if sampler_flags => {
            bail!(
                "--d/--m/--distractors/--reward-parents/--density-gg/--r-to-g/--policy-edges need a sampled structure, not explicit masks"
            )
        }
        _ => {}
    }
    if let Some(mech) = args.mechanism {
        cfg.mechanism.kind = match mech {
            Mechanism::Linear => MechanismKind::Linear,
            Mechanism::NonlinearAdditive => MechanismKind::NonlinearAdditive,
        };
    }
    if let Some(SpectralRadius(rho)) = args.spectral_radius {
        cfg.mechanism.spectral_radius = rho;
    }
    if let Some(n) = args.noise {
        cfg.noise.family = match n {
            Noise::Gaussian => NoiseFamily::Gaussian,
            Noise::Laplace => NoiseFamily::Laplace,
            Noise::StudentT => NoiseFamily::StudentT { dof: args.dof },
            Noise::Uniform => NoiseFamily::Uniform,
        };
    }
    if let Some(s) = args.noise_scale {
        cfg.noise.latent_scale = s;
    }
    if let Some(r) = args.reward {
        cfg.reward.family = match r {
            Reward::Linear => RewardFamily::Linear,
            Reward::Quadratic => RewardFamily::Quadratic,
            Reward::Nonlinear => RewardFamily::Nonlinear,
        };
        if matches!(r, Reward::Quadratic)
            && let StructureSource::Sampled(s) = &mut cfg.structure
        {
            // LQR needs a control cost on every action dimension
            s.density_ar = 1.0;
        }
    }
    if let Some(p) = args.policy {
        cfg.policy = match p {
            Policy::Exogenous => PolicySpec::default(),
            Policy::LinearFeedback => PolicySpec::LinearFeedback {
                gain_range: [0.3, 0.8],
                noise_scale: 0.5,
            },
            Policy::Lqr => PolicySpec::Lqr { noise_scale: 0.3 },
            Policy::Mixture => PolicySpec::Mixture {
                random: 0.4,
                medium: 0.3,
                expert: 0.3,
                random_scale: 1.0,
                noise_scale: 0.3,
                medium_gain: 0.5,
            },
        };
    }
    if let Some(k) = args.discrete {
        cfg.actions = ActionSpec::Discrete { levels: k };
    }
    if let Some(o) = args.observation {
        cfg.observation = match o {
            Observation::Identity => ObservationSpec::Identity,
            Observation::Patches => ObservationSpec::Patches {
                patch_dim: args.patch_dim,
                noise_scale: 0.1,
                distractor_patches: args.distractor_patches,
            },
            Observation::LinearMixing => ObservationSpec::LinearMixing {
                dim: args.patch_dim,
                noise_scale: 0.1,
            },
        };
    }
    if let Some(n) = args.episodes {
        cfg.episodes.n_episodes = n;
    }
    if let Some(t) = args.horizon {
        cfg.episodes.horizon = t;
    }
    if let Some(b) = args.burn_in {
        cfg.episodes.burn_in = b;
    }
    if args.stationary {
        cfg.episodes.initial = InitialState::Stationary;
    }
    cfg.validate().map_err(|e| from_config_file(args, e))?;
    Ok(cfg)
}

/// Dense setup work ([`GeneratorConfig::dense_flops`]) refused without `--no-cost-limit`:
/// 1e12 flops, about 5 minutes at [`DENSE_FLOPS_PER_S`], i.e. d ≳ 4600 with an exogenous
/// policy (one eigenvalues-only QR of the largest component, counted as d + 1), d ≳ 1500 for a
/// linear-quadratic model (the Riccati iteration is dense).
pub const MAX_DENSE_FLOPS: f64 = 1e12;
/// Speed of the setup's dense linear algebra (flops per second, one AMD EPYC core, AVX2) for
/// the time estimate in messages: nalgebra's Schur form reaches ≈ 3.4e9, the eigenvalues-only
/// QR about the same per flop.
const DENSE_FLOPS_PER_S: f64 = 3.4e9;

/// Refuses a config whose setup work is prohibitive, and says on stderr when it will be slow.
fn check_cost(cfg: &GeneratorConfig, no_limit: bool) -> anyhow::Result<()> {
    // a masks-file source: its d decides the cost (the file is read again by the generator)
    let resolved;
    let cfg = match &cfg.structure {
        StructureSource::File { path } => {
            let masks = super::dsep::load_masks(path)?;
            let mut c = cfg.clone();
            c.structure = StructureSource::Explicit { masks };
            resolved = c;
            &resolved
        }
        _ => cfg,
    };
    let Some(flops) = cfg.dense_flops() else {
        return Ok(());
    };
    let secs = flops / DENSE_FLOPS_PER_S;
    let (d, _) = cfg.dims().expect("dense_flops implies dims");
    if flops > MAX_DENSE_FLOPS && !no_limit {
        bail!(
            "d = {d}: the generator's setup needs up to ≈ {flops:.1e} flops of dense linear \
             algebra (eigenvalues of the {d} × {d} transition matrix, Riccati / Lyapunov \
             equations), about {} on one core; the limit is {MAX_DENSE_FLOPS:.0e}. Lower --d, \
             or pass --no-cost-limit to run it anyway",
            human_secs(secs)
        );
    }
    if secs > 5.0 {
        eprintln!(
            "generate: d = {d}: setting up the dynamics (dense linear algebra, up to ≈ \
             {flops:.1e} flops) takes up to about {} before the first row",
            human_secs(secs)
        );
    }
    Ok(())
}

fn human_secs(s: f64) -> String {
    if s < 120.0 {
        format!("{s:.0} s")
    } else if s < 7200.0 {
        format!("{:.0} min", s / 60.0)
    } else {
        format!("{:.1} h", s / 3600.0)
    }
}

/// Names the config file in an error about the config it gave (after the flags).
fn from_config_file(args: &GenerateArgs, e: adacred_synthetic::SynthError) -> anyhow::Error {
    match &args.config {
        Some(p) => anyhow::anyhow!("{} (with the command-line flags applied): {e}", p.display()),
        None => e.into(),
    }
}

/// Runs `adacred generate`.
///
/// # Errors
/// Invalid config, generator errors, I/O errors.
pub fn run(args: &GenerateArgs) -> anyhow::Result<()> {
    if args.print_default_config {
        println!("{}", GeneratorConfig::default().to_json_pretty());
        return Ok(());
    }
    let cfg = build_config(args)?;
    let out = args.out.as_ref().expect("clap requires --out");
    check_cost(&cfg, args.no_cost_limit)?;
    let started = std::time::Instant::now();
    let generator = Generator::new(&cfg).map_err(|e| from_config_file(args, e))?;
    let setup = started.elapsed().as_secs_f64();
    let kept = adacred_synthetic::io::dir::prepare_out_dir(out, args.force)?;
    if !kept.is_empty() {
        eprintln!(
            "note: kept {} file(s) in {} that adacred does not write: {}",
            kept.len(),
            out.display(),
            kept.join(", ")
        );
    }
    let total_rows = cfg.n_rows();
    let values = total_rows as f64 * (generator.d() + generator.m() + 3) as f64;
    // progress on stderr when the run takes more than a few seconds: ≳ 2e8 values
    let long = values > 2e8 || setup > 5.0;
    if long {
        eprintln!(
            "generate: setup (masks, weights, stability) took {setup:.1} s; {total_rows} rows \
             × {} values (≈ {:.1} GB as NPY) to go",
            generator.d() + generator.m() + 3,
            values * 8.0 / 1e9
        );
    }
    if total_rows > 20_000_000 && !args.stream {
        eprintln!(
            "generate: {total_rows} rows held in memory (≈ {:.1} GB); --stream writes them with \
             constant memory",
            (total_rows * (generator.d() + generator.m() + 1) * 8) as f64 / 1e9
        );
    }
    let format = TrajectoryFormat::from(args.format);
    let rows = if args.stream {
        // a line per 10 % when the run is long enough to wonder
        let mut shown = 0;
        let t0 = std::time::Instant::now();
        generator.stream_to_dir_as(out, format, |done, total| {
            let tenth = done * 10 / total;
            if long && tenth > shown {
                shown = tenth;
                let el = t0.elapsed().as_secs_f64();
                eprintln!(
                    "generate: {done}/{total} episodes ({tenth}0 %), {el:.0} s, ≈ {:.0} s left",
                    el * (total - done) as f64 / done as f64
                );
            }
        })?
    } else {
        let t0 = std::time::Instant::now();
        let ds = generator.generate()?;
        if long {
            eprintln!(
                "generate: {} rows generated in {:.1} s; writing {}",
                ds.n_rows(),
                t0.elapsed().as_secs_f64(),
                out.display()
            );
        }
        ds.write_dir_as(out, format)?;
        ds.n_rows()
    };
    println!(
        "wrote {}: {} episodes × {} rows = {rows} rows (d = {}, m = {}){}",
        out.display(),
        cfg.episodes.n_episodes,
        cfg.episodes.horizon,
        generator.d(),
        generator.m(),
        if args.stream { ", streamed" } else { "" }
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Wrap {
        #[command(flatten)]
        args: GenerateArgs,
    }

    fn parse(argv: &[&str]) -> GenerateArgs {
        Wrap::try_parse_from(std::iter::once("generate").chain(argv.iter().copied()))
            .unwrap()
            .args
    }

    #[test]
    fn multi_word_values_take_either_separator_as_in_config_files_and_grids() {
        for (flag, values) in [
            (
                "--mechanism",
                [
                    "nonlinear-additive",
                    "nonlinear_additive",
                    "Nonlinear_Additive",
                ],
            ),
            ("--noise", ["student-t", "student_t", "Student-T"]),
            (
                "--policy",
                ["linear-feedback", "linear_feedback", "LINEAR_FEEDBACK"],
            ),
            (
                "--observation",
                ["linear-mixing", "linear_mixing", "Linear-Mixing"],
            ),
        ] {
            let cfgs: Vec<String> = values
                .iter()
                .map(|v| {
                    let a = parse(&["--out", "x", flag, v]);
                    format!("{:?}", build_config(&a).unwrap())
                })
                .collect();
            assert!(cfgs.iter().all(|c| *c == cfgs[0]), "{flag}");
            assert_ne!(
                cfgs[0],
                format!("{:?}", build_config(&parse(&["--out", "x"])).unwrap()),
                "{flag} changes the config"
            );
        }
        let a = parse(&["--out", "x", "--mechanism", "nonlinear_additive"]);
        assert_eq!(
            build_config(&a).unwrap().mechanism.kind,
            MechanismKind::NonlinearAdditive
        );
    }

    #[test]
    fn flags_override_the_default_config() {
        let a = parse(&[
            "--out",
            "x",
            "--seed",
            "7",
            "--d",
            "20",
            "--distractors",
            "4",
            "--reward",
            "quadratic",
            "--policy",
            "lqr",
            "--episodes",
            "3",
            "--stationary",
        ]);
        let cfg = build_config(&a).unwrap();
        assert_eq!(cfg.seed, 7);
        assert_eq!(cfg.episodes.n_episodes, 3);
        assert_eq!(cfg.episodes.initial, InitialState::Stationary);
        match &cfg.structure {
            StructureSource::Sampled(s) => {
                assert_eq!((s.d, s.n_distractors, s.density_ar), (20, 4, 1.0))
            }
            s => panic!("{s:?}"),
        }
        assert!(matches!(cfg.policy, PolicySpec::Lqr { .. }));
        // range errors surface with the field name
        let a = parse(&["--out", "x", "--horizon", "1"]);
        assert!(
            build_config(&a)
                .unwrap_err()
                .to_string()
                .contains("episodes.horizon")
        );
        // --spectral-radius sets the rescale target, or turns it off
        let a = parse(&["--out", "x", "--spectral-radius", "0.95"]);
        assert_eq!(
            build_config(&a).unwrap().mechanism.spectral_radius,
            Some(0.95)
        );
        let a = parse(&["--out", "x", "--spectral-radius", "none"]);
        assert_eq!(build_config(&a).unwrap().mechanism.spectral_radius, None);
        for bad in ["1", "0", "-0.5", "1.5", "NaN", "x"] {
            let e = Wrap::try_parse_from(["generate", "--out", "x", "--spectral-radius", bad])
                .err()
                .unwrap()
                .to_string();
            assert!(e.contains("--spectral-radius"), "{bad}: {e}");
        }
        // sampler flags contradict explicit masks
        let a = parse(&["--out", "x", "--masks", "m.json", "--d", "3"]);
        assert!(build_config(&a).is_err());
        // --out is required unless printing the default config
        assert!(Wrap::try_parse_from(["generate"]).is_err());
        assert!(Wrap::try_parse_from(["generate", "--print-default-config"]).is_ok());
    }
}
