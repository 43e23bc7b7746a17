//! Every validation path returns its typed error (never a panic): wrong dimensions, non-0/1
//! entries, unstable dynamics, impossible sampler requests, inapplicable LQR, malformed files.
// Tests start from the default config and change one field at a time, for readability.
#![allow(clippy::field_reassign_with_default)]

use adacred_causal::{CausalError, Masks};
use adacred_synthetic::{
    ActionSpec, Dataset, Generator, GeneratorConfig, MechanismKind, PolicySpec, RewardFamily,
    Simulator, StructureSource, StructureSpec, SynthError,
};

fn explicit(json: &str) -> GeneratorConfig {
    let masks = Masks::from_json(json).unwrap();
    GeneratorConfig {
        structure: StructureSource::Explicit { masks },
        ..Default::default()
    }
}

const E1: &str = r#"{"g_to_g":[[0,0],[1,0]],"a_to_g":[[1],[0]],"r_to_g":[1,0],
    "g_to_r":[1,0],"a_to_r":[1],"g_to_o":[1,1]}"#;

#[test]
fn masks_in_config_json_are_validated() {
    // wrong dimension: g_to_g has 2 rows for d = 3
    let bad_dims = r#"{"structure":{"kind":"explicit","masks":{"g_to_g":[[1,0],[0,1]],
        "a_to_g":[[0],[0],[0]],"r_to_g":[0,0,0],"g_to_r":[1,0,0],"a_to_r":[0],"g_to_o":[1,1,1]}}}"#;
    let e = GeneratorConfig::from_json(bad_dims)
        .unwrap_err()
        .to_string();
    assert!(e.contains("g_to_g") && e.contains("3 rows"), "{e}");
    // entry 2
    let bad_entry = bad_dims.replace("[[1,0],[0,1]]", "[[1,0,0],[0,2,0],[0,0,1]]");
    let e = GeneratorConfig::from_json(&bad_entry)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("entries must be 0 or 1") && e.contains("(1, 1) = 2"),
        "{e}"
    );
    // unknown field
    let e = GeneratorConfig::from_json(r#"{"sead": 3}"#).unwrap_err();
    assert!(matches!(e, SynthError::InvalidConfig { .. }), "{e}");
    // Masks::new itself
    let mut data = Masks::from_json(E1).unwrap().to_data();
    data.a_to_g.pop();
    assert!(matches!(
        Masks::new(data),
        Err(CausalError::MaskShape {
            field: "a_to_g",
            ..
        })
    ));
}

/// An edit of the default config.
type Edit = Box<dyn Fn(&mut GeneratorConfig)>;

#[test]
fn config_fields_out_of_range_name_the_field() {
    let cases: Vec<(&str, Edit)> = vec![
        (
            "mechanism.weight_range",
            Box::new(|c| c.mechanism.weight_range = [0.0, 1.0]),
        ),
        (
            "mechanism.weight_range",
            Box::new(|c| c.mechanism.weight_range = [2.0, 1.0]),
        ),
        (
            "mechanism.spectral_radius",
            Box::new(|c| c.mechanism.spectral_radius = Some(1.0)),
        ),
        (
            "noise.latent_scale",
            Box::new(|c| c.noise.latent_scale = 0.0),
        ),
        (
            "noise.reward_scale",
            Box::new(|c| c.noise.reward_scale = f64::NAN),
        ),
        (
            "noise.family.student_t.dof",
            Box::new(|c| c.noise.family = adacred_synthetic::NoiseFamily::StudentT { dof: 1.5 }),
        ),
        (
            "reward.weight_range",
            Box::new(|c| c.reward.weight_range = [-1.0, 1.0]),
        ),
        (
            "actions.discrete.levels",
            Box::new(|c| c.actions = ActionSpec::Discrete { levels: 1 }),
        ),
        ("episodes.horizon", Box::new(|c| c.episodes.horizon = 1)),
        (
            "episodes.n_episodes",
            Box::new(|c| c.episodes.n_episodes = 0),
        ),
        ("episodes.discount", Box::new(|c| c.episodes.discount = 0.0)),
        (
            "policy.random + policy.medium + policy.expert",
            Box::new(|c| {
                c.policy = PolicySpec::Mixture {
                    random: 0.5,
                    medium: 0.5,
                    expert: 0.5,
                    random_scale: 1.0,
                    noise_scale: 0.1,
                    medium_gain: 0.5,
                }
            }),
        ),
        (
            "observation.patch_dim",
            Box::new(|c| {
                c.observation = adacred_synthetic::ObservationSpec::Patches {
                    patch_dim: 0,
                    noise_scale: 0.1,
                    distractor_patches: 0,
                }
            }),
        ),
        (
            "mechanism.functions",
            Box::new(|c| {
                c.mechanism.kind = MechanismKind::NonlinearAdditive;
                c.mechanism.functions.clear();
            }),
        ),
    ];
    for (field, edit) in cases {
        let mut cfg = GeneratorConfig::default();
        edit(&mut cfg);
        match Generator::new(&cfg) {
            Err(SynthError::InvalidConfig { field: f, .. }) => assert_eq!(f, field),
            other => panic!("{field}: expected InvalidConfig, got {other:?}"),
        }
    }
}

#[test]
fn impossible_sampler_requests_say_why() {
    for (spec, needle) in [
        (
            StructureSpec {
                n_distractors: 10,
                ..Default::default()
            },
            "1 <= |g^min| < d",
        ),
        (
            StructureSpec {
                n_distractors: 0,
                ..Default::default()
            },
            "1 <= |g^min| < d",
        ),
        (
            StructureSpec {
                n_reward_parents: 8,
                ..Default::default()
            },
            "n_reward_parents",
        ),
        (
            StructureSpec {
                n_policy_edges: 100,
                ..Default::default()
            },
            "m·d",
        ),
    ] {
        let cfg = GeneratorConfig {
            structure: StructureSource::Sampled(spec),
            ..Default::default()
        };
        match Generator::new(&cfg) {
            Err(e @ SynthError::ImpossibleStructure(_)) => {
                assert!(e.to_string().contains(needle), "{e}")
            }
            other => panic!("expected ImpossibleStructure, got {other:?}"),
        }
    }
}

#[test]
fn unstable_dynamics_are_refused() {
    // E1 structure with strong r→g feedback: g0 → r → g0 loop of gain 2·2 = 4
    let mut cfg = explicit(E1);
    cfg.mechanism.weight_range = [2.0, 2.0];
    cfg.mechanism.spectral_radius = Some(0.5);
    cfg.reward.weight_range = [2.0, 2.0];
    match Generator::new(&cfg) {
        Err(SynthError::Unstable { what, radius, .. }) => {
            assert!(what.contains("augmented (g, r)"), "{what}");
            assert!(radius >= 1.0);
        }
        other => panic!("{other:?}"),
    }
    // no rescaling and weights > 1 on self-loops
    let mut cfg = GeneratorConfig::default();
    cfg.mechanism.spectral_radius = None;
    cfg.mechanism.weight_range = [1.5, 2.0];
    assert!(matches!(
        Generator::new(&cfg),
        Err(SynthError::Unstable { .. })
    ));
    // quadratic reward inside an r→g loop has no bound
    let mut cfg = explicit(E1);
    cfg.reward.family = RewardFamily::Quadratic;
    assert!(matches!(
        Generator::new(&cfg),
        Err(SynthError::NotApplicable(_))
    ));
    // the same E1 structure with modest weights is fine
    let mut cfg = explicit(E1);
    cfg.mechanism.weight_range = [0.5, 0.5];
    cfg.reward.weight_range = [0.5, 0.5];
    Generator::new(&cfg).unwrap();
}

#[test]
fn policy_and_structure_contradictions_are_typed() {
    // LQR with a linear reward
    let cfg = GeneratorConfig {
        policy: PolicySpec::Lqr { noise_scale: 0.1 },
        ..Default::default()
    };
    let e = Generator::new(&cfg).unwrap_err();
    assert!(
        matches!(&e, SynthError::NotApplicable(s) if s.contains("quadratic")),
        "{e}"
    );
    // linear feedback without policy edges
    let cfg = GeneratorConfig {
        policy: PolicySpec::LinearFeedback {
            gain_range: [0.5, 1.0],
            noise_scale: 0.5,
        },
        ..Default::default()
    };
    assert!(matches!(
        Generator::new(&cfg),
        Err(SynthError::InvalidConfig { field, .. }) if field == "policy.kind"
    ));
    // exogenous policy with policy edges
    let cfg = GeneratorConfig {
        structure: StructureSource::Sampled(StructureSpec {
            n_policy_edges: 2,
            ..Default::default()
        }),
        ..Default::default()
    };
    assert!(matches!(
        Generator::new(&cfg),
        Err(SynthError::InvalidConfig { field, .. }) if field == "policy.kind"
    ));
    // discrete actions with m = 2
    let cfg = GeneratorConfig {
        actions: ActionSpec::Discrete { levels: 3 },
        ..Default::default()
    };
    assert!(matches!(
        Generator::new(&cfg),
        Err(SynthError::InvalidConfig { field, .. }) if field == "actions.discrete"
    ));
    // stationary start outside the linear-Gaussian case
    let mut cfg = GeneratorConfig::default();
    cfg.reward.family = RewardFamily::Nonlinear;
    cfg.episodes.initial = adacred_synthetic::InitialState::Stationary;
    assert!(matches!(
        Generator::new(&cfg),
        Err(SynthError::NotApplicable(_))
    ));
    // the augmented system is refused for nonlinear models
    let mut cfg = GeneratorConfig::default();
    cfg.mechanism.kind = MechanismKind::NonlinearAdditive;
    let g = Generator::new(&cfg).unwrap();
    assert!(matches!(
        g.weights().augmented_system(),
        Err(SynthError::NotApplicable(_))
    ));
    // simulator: wrong action length, NaN, no expert for linear reward
    let mut sim = Simulator::new(&GeneratorConfig::default()).unwrap();
    assert!(matches!(
        sim.step(&[1.0]),
        Err(SynthError::InvalidArgument { name: "action", .. })
    ));
    assert!(sim.step(&[f64::NAN, 0.0]).is_err());
    assert!(matches!(
        sim.expert_return(3, 0),
        Err(SynthError::NotApplicable(_))
    ));
    assert!(adacred_synthetic::normalized_score(1.0, 2.0, 2.0).is_err());
}

fn csv_error(text: &str) -> (usize, String, String) {
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path().join("t.csv");
    std::fs::write(&p, text).unwrap();
    match Dataset::read_csv(&p, None) {
        Err(SynthError::Format {
            line,
            column,
            message,
            ..
        }) => (line, column, message),
        other => panic!("expected a Format error for {text:?}, got {other:?}"),
    }
}

#[test]
fn malformed_csv_rows_report_line_and_column() {
    let h = "episode,t,g0,g1,a0,r\n";
    let ok = "0,0,1,2,3,0\n";
    let cases = [
        (format!("{h}{ok}0,1,1,2,3\n"), 3, "-", "5 fields"),
        (format!("{h}{ok}0,1,1,2,3,4,5\n"), 3, "-", "7 fields"),
        (
            format!("{h}{ok}0,1,1,x,3,4\n"),
            3,
            "g1 (#3)",
            "not a number",
        ),
        (
            format!("{h}{ok}0,1,1,inf,3,4\n"),
            3,
            "g1 (#3)",
            "non-finite",
        ),
        (
            format!("{h}{ok}0,1,1,2,NaN,4\n"),
            3,
            "a0 (#4)",
            "non-finite",
        ),
        (
            format!("{h}{ok}0.5,1,1,2,3,4\n"),
            3,
            "episode (#0)",
            "not an integer",
        ),
        (
            format!("{h}{ok}-1,1,1,2,3,4\n"),
            3,
            "episode (#0)",
            "not an integer",
        ),
        (
            format!("{h}{ok}0,1.5,1,2,3,4\n"),
            3,
            "t (#1)",
            "not an integer",
        ),
        (
            format!("{h}{ok}0,2,1,2,3,4\n"),
            3,
            "t (#1)",
            "increase by 1",
        ),
        (
            format!("{h}{ok}1,0,1,2,3,4\n0,1,1,2,3,4\n"),
            4,
            "episode (#0)",
            "contiguous",
        ),
        (
            "episode,t,g0,g2,a0,r\n0,0,1,2,3,4\n".to_string(),
            1,
            "#3",
            "expected `g1`",
        ),
        (
            "episode,time,g0,a0,r\n".to_string(),
            1,
            "#1",
            "expected `t`",
        ),
        ("episode,t,a0,r\n".to_string(), 1, "#2", "expected `g0`"),
        ("episode,t,g0,a0,rew\n".to_string(), 1, "#4", "expected `r`"),
        (h.to_string(), 1, "-", "no data rows"),
        (String::new(), 1, "-", "empty file"),
    ];
    for (text, line, column, needle) in cases {
        let (l, c, msg) = csv_error(&text);
        assert_eq!((l, c.as_str()), (line, column), "{text:?}: {msg}");
        assert!(msg.contains(needle), "{text:?}: `{msg}` lacks `{needle}`");
    }
    // a missing file is an Io error naming the path
    let e = Dataset::read_csv(std::path::Path::new("/nonexistent/x.csv"), None).unwrap_err();
    assert!(matches!(e, SynthError::Io { .. }));
    assert!(e.to_string().contains("/nonexistent/x.csv"));
}

#[test]
fn malformed_dataset_directories_are_reported() {
    let mut cfg = GeneratorConfig::default();
    cfg.episodes.n_episodes = 3;
    let ds = Generator::new(&cfg).unwrap().generate().unwrap();
    let tmp = tempfile::tempdir().unwrap();
    // each case edits one file of a fresh write; the manifest is removed so that the file's
    // own validation (not the manifest's hash check) is what reports it
    let fresh = || {
        ds.write_dir(tmp.path()).unwrap();
        std::fs::remove_file(tmp.path().join("manifest.json")).unwrap();
    };
    let format_error_in = |name: &str| match Dataset::read_dir(tmp.path()) {
        Err(SynthError::Format { file, message, .. }) => {
            assert!(file.ends_with(name), "{} instead of {name}", file.display());
            message
        }
        other => panic!("expected a format error in {name}, got {other:?}"),
    };
    // masks of another dimension: the error names masks.json and both dimensions
    fresh();
    std::fs::write(
        tmp.path().join("masks.json"),
        r#"{"g_to_g":[[1]],"a_to_g":[[0,0]],"r_to_g":[0],"g_to_r":[1],"a_to_r":[0,0],"g_to_o":[1]}"#,
    )
    .unwrap();
    let msg = format_error_in("masks.json");
    assert!(msg.contains("d = 1") && msg.contains("d = 10"), "{msg}");
    // a config.json of another d than the trajectories
    fresh();
    let mut other = cfg.clone();
    if let adacred_synthetic::StructureSource::Sampled(s) = &mut other.structure {
        s.d = 7;
        s.n_distractors = 2;
    }
    std::fs::write(tmp.path().join("config.json"), other.to_json_pretty()).unwrap();
    let msg = format_error_in("config.json");
    assert!(msg.contains("d = 7") && msg.contains("d = 10"), "{msg}");
    // truncated NPY is reported once the CSV is gone, as truncated
    fresh();
    std::fs::remove_file(tmp.path().join("trajectories.csv")).unwrap();
    Dataset::read_dir(tmp.path()).unwrap();
    let npy = std::fs::read(tmp.path().join("trajectories.npy")).unwrap();
    std::fs::write(tmp.path().join("trajectories.npy"), &npy[..npy.len() - 8]).unwrap();
    let msg = format_error_in("trajectories.npy");
    assert!(msg.contains("truncated"), "{msg}");
    // episodes.json disagreeing with the trajectories
    fresh();
    std::fs::write(tmp.path().join("episodes.json"), "[]").unwrap();
    format_error_in("episodes.json");
    // an empty directory is not a dataset directory (and says so, not "columns.json")
    let empty = tempfile::tempdir().unwrap();
    let err = Dataset::read_dir(empty.path()).unwrap_err().to_string();
    assert!(err.contains("not a dataset directory"), "{err}");
}

/// Multi-word names take `-` as well as `_` (as `adacred generate --mechanism
/// nonlinear-additive` and the sweep grids spell them); the written config keeps `_`.
#[test]
fn multi_word_names_in_config_json_take_either_separator() {
    let snake = r#"{"mechanism":{"kind":"nonlinear_additive"},"noise":{"family":{"student_t":{"dof":5.0}}},
        "policy":{"kind":"linear_feedback","gain_range":[0.3,0.8],"noise_scale":0.5},
        "observation":{"kind":"linear_mixing","dim":4,"noise_scale":0.1},
        "episodes":{"initial":"standard_normal"}}"#;
    let kebab = snake
        .replace("nonlinear_additive", "nonlinear-additive")
        .replace("student_t", "student-t")
        .replace("linear_feedback", "linear-feedback")
        .replace("linear_mixing", "linear-mixing")
        .replace("standard_normal", "standard-normal");
    assert_ne!(snake, kebab);
    let a = GeneratorConfig::from_json(snake).unwrap();
    let b = GeneratorConfig::from_json(&kebab).unwrap();
    assert_eq!(a, b);
    assert_eq!(a.mechanism.kind, MechanismKind::NonlinearAdditive);
    assert!(matches!(a.policy, PolicySpec::LinearFeedback { .. }));
    // written back in the one canonical spelling
    let out = b.to_json_pretty();
    assert!(out.contains("\"nonlinear_additive\"") && !out.contains("nonlinear-additive"));
}
