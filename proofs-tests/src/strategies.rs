//! proptest strategies for masks, weights and horizons, with named size constants.

use adacred_causal::{Masks, MasksData};
use proptest::prelude::*;

/// Largest number of latents generated.
pub const MAX_D: usize = 8;
/// Largest number of action dimensions generated.
pub const MAX_M: usize = 2;

/// Random masks with 1..=`MAX_D` latents and 0..=`MAX_M` actions, no policy edges.
pub fn masks() -> impl Strategy<Value = Masks> {
    (1..=MAX_D, 0..=MAX_M).prop_flat_map(|(d, m)| {
        (
            proptest::collection::vec(proptest::collection::vec(0i64..=1, d), d),
            proptest::collection::vec(proptest::collection::vec(0i64..=1, m), d),
            proptest::collection::vec(0i64..=1, d),
            proptest::collection::vec(0i64..=1, d),
            proptest::collection::vec(0i64..=1, m),
        )
            .prop_map(|(g_to_g, a_to_g, r_to_g, g_to_r, a_to_r)| {
                let d = g_to_r.len();
                Masks::new(MasksData {
                    g_to_g,
                    a_to_g,
                    r_to_g,
                    g_to_r,
                    a_to_r,
                    g_to_o: vec![1; d],
                    policy: None,
                })
                .expect("strategy builds valid masks")
            })
    })
}
