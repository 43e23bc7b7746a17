//! The errata searches: the first structure of [`adacred_causal::structures::enumerate`]
//! (fewest edges first, a fixed order) for which a predicate finds a witness.

use adacred_causal::Masks;
use adacred_causal::structures::{SlotKinds, enumerate};

use crate::error::{ExperimentsError, Result};

/// The first structure over `dims` (varying `kinds`, latents observed or not) for which `hit`
/// returns `Some`, with what it returned and the number of structures examined.
///
/// # Errors
/// A search space too large, `hit`'s error, or [`ExperimentsError::NoCounterexample`].
pub(super) fn search<T>(
    id: &'static str,
    dims: &[(usize, usize)],
    kinds: SlotKinds,
    observed: bool,
    mut hit: impl FnMut(&Masks) -> Result<Option<T>>,
) -> Result<(Masks, T, usize)> {
    let mut examined = 0;
    for ms in enumerate(dims, kinds, observed)? {
        examined += 1;
        if let Some(t) = hit(&ms)? {
            return Ok((ms, t, examined));
        }
    }
    Err(ExperimentsError::NoCounterexample { id, examined })
}
