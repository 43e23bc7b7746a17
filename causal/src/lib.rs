//! # adacred-causal
//!
//! The vocabulary of adacred (variables, masks, the lagged data view) and the causal machinery
//! built on it: DBN graphs and d-separation, the population oracle of linear-Gaussian models,
//! statistical conditional-independence tests, structure recovery by full lagged conditioning
//! (corrected Theorem 2 of the AdaCred paper), and sparse linear mask learners.
//!
//! Conventions (docs/THEORY.md, Definitions): paper lag indexing (slice t-1 produces slice t), masks with
//! row = child and column = parent, JSON field names `g_to_g`, `a_to_g`, `r_to_g`, `g_to_r`,
//! `a_to_r`, `g_to_o`, `policy`.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod ci;
mod confirm;
pub mod credit;
mod data;
pub mod dsep;
mod error;
pub mod graph;
pub mod lasso;
mod learn;
mod masks;
mod multitest;
mod names;
pub mod population;
pub mod recover;
mod stats;
pub mod structures;
mod theorem1;
mod theory;
mod var;

pub use ci::covariance::ColumnSource;
pub use ci::{
    CiResult, CiTest, DsepOracle, FisherZ, G2, PopulationOracle, Rcit, RcitParams, StudentT,
    TestKind,
};
pub use confirm::{Confirmation, EdgeTest, confirm_edges};
pub use credit::{
    CreditAnalysis, CreditAnalysisBuilder, CreditAnalysisReport, DirectCredit, HorizonCredit,
    HorizonScreen, HorizonTest, SetMetrics, cluster_robust_pvalues, default_horizons,
    direct_credit, direct_credit_columns, direct_credit_default, direct_credit_horizons,
    population_horizon_coefficients, population_rtg_coefficients,
    population_rtg_coefficients_feedback, returns_to_go, structural_credit,
};
pub use data::{LaggedData, gram, unit_hash};
pub use dsep::{DsepGraph, DsepResult, Method, check_active_path};
pub use error::{CausalError, Result};
pub use graph::{Dag, Dbn, Unrolled, summary_graph};
pub use lasso::{LassoFit, LassoLearner, LassoParams, LassoValidParams, Selection, SelectionRule};
pub use learn::{
    EdgeScores, FeatureCoef, LearnedStructure, MaskLearner, ScoreKind, StructureBuilder,
    TargetSummary, edge_metrics,
};
pub use masks::{Masks, MasksData};
pub use multitest::{Correction, MultitestResult, adjust_p_values, multitest};
pub use names::VarNames;
pub use population::{
    FaithfulnessMargin, LinearGaussianSem, LinearGaussianSemData, PopulationCovariance,
    WindowCovariance, WindowStart,
};
pub use stats::joint_cluster_pvalues;
pub use structures::{Slot, SlotKinds, Structures, enumerate as enumerate_structures};
pub use theorem1::{
    ActionConditioning, Form, NecessityCheck, SufficiencyViolation, THEOREM1_MAX_WORK,
    THEOREM1_VISITS_PER_SECOND, Theorem1Config, Theorem1Report, default_horizon,
    paper_form_theorem1, reward_path_depth, sufficiency_lag_bound, theorem1, theorem1_do,
    theorem1_queries, theorem1_with, theorem1_with_progress, theorem1_work,
};
pub use theory::{SufficientSet, compact_set, distractors, g_min, g_min_mask, sufficient_set};
pub use var::{Node, Var, parse_var_list};
