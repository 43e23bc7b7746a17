//! Query validation shared by every CI test, and the contract checkers every [`CiTest`] must pass.
//!
//! [`check_query`] / [`check_full_conditional_query`] are what implementations call before they
//! compute anything: X = Y, X or Y inside Z, and duplicates in Z are a
//! [`CausalError::InvalidQuery`] naming the variable. The `contract_*` functions are the shared
//! checkers (statrs' `check_continuous_distribution` pattern): tests run them against every CI
//! test of the crate, and other crates (the d-separation oracle, proofs-tests) can run them too.
//! They return `Err(description)` instead of panicking so the caller decides how to report.

use crate::ci::{CiResult, CiTest};
use crate::error::{CausalError, Result};
use crate::var::Var;

/// Validates a CI query "X ⟂ Y | Z": X ≠ Y, neither in Z, Z without duplicates.
///
/// # Errors
/// [`CausalError::InvalidQuery`] naming the offending variable.
///
/// ```
/// use adacred_causal::{Var, ci::checks::check_query};
/// assert!(check_query(Var::g(0, -1), Var::g(1, 0), &[Var::r(-1)]).is_ok());
/// let e = check_query(Var::g(0, -1), Var::g(1, 0), &[Var::g(0, -1)]).unwrap_err();
/// assert!(e.to_string().contains("g0@-1"));
/// ```
pub fn check_query(x: Var, y: Var, z: &[Var]) -> Result<()> {
    if x == y {
        return Err(CausalError::InvalidQuery(format!(
            "X and Y are the same variable {x}"
        )));
    }
    for (k, &v) in z.iter().enumerate() {
        if v == x || v == y {
            let role = if v == x { "X" } else { "Y" };
            return Err(CausalError::InvalidQuery(format!(
                "{role} = {v} is also in the conditioning set Z"
            )));
        }
        if z[..k].contains(&v) {
            return Err(CausalError::InvalidQuery(format!(
                "{v} appears twice in the conditioning set Z"
            )));
        }
    }
    Ok(())
}

/// Validates a full-conditional query: `y` not among the candidates, candidates distinct and
/// non-empty.
///
/// # Errors
/// [`CausalError::InvalidQuery`] naming the offending variable.
pub fn check_full_conditional_query(y: Var, candidates: &[Var]) -> Result<()> {
    if candidates.is_empty() {
        return Err(CausalError::InvalidQuery(format!(
            "full-conditional tests of target {y}: the candidate set is empty"
        )));
    }
    for (k, &v) in candidates.iter().enumerate() {
        if v == y {
            return Err(CausalError::InvalidQuery(format!(
                "target {y} is also among its own candidates"
            )));
        }
        if candidates[..k].contains(&v) {
            return Err(CausalError::InvalidQuery(format!(
                "candidate {v} appears twice"
            )));
        }
    }
    Ok(())
}

/// Formats a variable set as `{g0@-1, r@-1}` for error messages.
pub(crate) fn fmt_set(vars: &[Var]) -> String {
    let items: Vec<String> = vars.iter().map(Var::to_string).collect();
    format!("{{{}}}", items.join(", "))
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * (1.0 + a.abs().max(b.abs()))
}

fn results_close(a: &CiResult, b: &CiResult, tol: f64) -> bool {
    close(a.p_value, b.p_value, tol)
        && close(a.statistic, b.statistic, tol)
        && close(a.effect, b.effect, tol)
        && a.dof == b.dof
        && a.n == b.n
}

/// Checks one result: every field finite, p-value in [0, 1].
///
/// # Errors
/// A description of the violated rule.
pub fn contract_result(r: &CiResult) -> std::result::Result<(), String> {
    if !(0.0..=1.0).contains(&r.p_value) {
        return Err(format!("p-value {} outside [0, 1]", r.p_value));
    }
    for (name, v) in [
        ("statistic", r.statistic),
        ("effect", r.effect),
        ("dof", r.dof),
    ] {
        if !v.is_finite() {
            return Err(format!("{name} = {v} is not finite"));
        }
    }
    Ok(())
}

/// Checks the value rules on a valid query "x ⟂ y | z": a valid result; symmetric in X and Y;
/// invariant to the order of Z (reversed and rotated); and [`CiTest::full_conditional`] of `y`
/// over `z ∪ {x}` agrees with [`CiTest::test`] for `x` (relative tolerance `tol` on p-value,
/// statistic and effect; dof and n exactly).
///
/// # Errors
/// A description of the first violated rule, naming the test and the query.
pub fn contract_values(
    test: &dyn CiTest,
    x: Var,
    y: Var,
    z: &[Var],
    tol: f64,
) -> std::result::Result<(), String> {
    let q = format!("{}: {x} _||_ {y} | {}", test.name(), fmt_set(z));
    let base = test.test(x, y, z).map_err(|e| format!("{q}: error {e}"))?;
    contract_result(&base).map_err(|e| format!("{q}: {e}"))?;
    let swapped = test
        .test(y, x, z)
        .map_err(|e| format!("{q} swapped: {e}"))?;
    if !results_close(&base, &swapped, tol) {
        return Err(format!(
            "{q}: not symmetric in X and Y: {base:?} vs {swapped:?}"
        ));
    }
    let mut rev = z.to_vec();
    rev.reverse();
    let mut rot = z.to_vec();
    if !rot.is_empty() {
        rot.rotate_left(1);
    }
    for zz in [rev, rot] {
        let r = test
            .test(x, y, &zz)
            .map_err(|e| format!("{q} reordered: {e}"))?;
        if !results_close(&base, &r, tol) {
            return Err(format!(
                "{q}: depends on the order of Z ({}): {base:?} vs {r:?}",
                fmt_set(&zz)
            ));
        }
    }
    let mut cands = z.to_vec();
    cands.push(x);
    let fc = test
        .full_conditional(y, &cands)
        .map_err(|e| format!("{q} full_conditional: {e}"))?;
    if fc.len() != cands.len() {
        return Err(format!(
            "{q}: full_conditional returned {} results for {} candidates",
            fc.len(),
            cands.len()
        ));
    }
    let last = fc[cands.len() - 1];
    if !results_close(&base, &last, tol) {
        return Err(format!(
            "{q}: full_conditional disagrees with test: {last:?} vs {base:?}"
        ));
    }
    for r in &fc {
        contract_result(r).map_err(|e| format!("{q} full_conditional: {e}"))?;
    }
    Ok(())
}

/// Checks the error rules: X = Y, X in Z, Y in Z and an unknown variable (as X, as Y, in Z) are
/// errors whose message names the offending variable; the unknown one is
/// [`CausalError::UnknownVariable`]. `z` must be non-empty and not contain `x`, `y`;
/// `unknown` must be a variable the test does not know.
///
/// # Errors
/// A description of the first violated rule.
pub fn contract_errors(
    test: &dyn CiTest,
    x: Var,
    y: Var,
    z: &[Var],
    unknown: Var,
) -> std::result::Result<(), String> {
    let name = test.name();
    let expect_err = |what: &str,
                      r: Result<CiResult>,
                      must_name: Var,
                      unknown_kind: bool|
     -> std::result::Result<(), String> {
        match r {
            Ok(v) => Err(format!("{name}: {what} gave Ok({v:?}), expected an error")),
            Err(e) => {
                if unknown_kind && !matches!(e, CausalError::UnknownVariable { .. }) {
                    return Err(format!(
                        "{name}: {what}: expected UnknownVariable, got {e:?}"
                    ));
                }
                if !e.to_string().contains(&must_name.to_string()) {
                    return Err(format!(
                        "{name}: {what}: error `{e}` does not name {must_name}"
                    ));
                }
                Ok(())
            }
        }
    };
    expect_err("X = Y", test.test(x, x, z), x, false)?;
    let mut zx = z.to_vec();
    zx.push(x);
    expect_err("X in Z", test.test(x, y, &zx), x, false)?;
    let mut zy = z.to_vec();
    zy.insert(0, y);
    expect_err("Y in Z", test.test(x, y, &zy), y, false)?;
    expect_err("unknown X", test.test(unknown, y, z), unknown, true)?;
    expect_err("unknown Y", test.test(x, unknown, z), unknown, true)?;
    let mut zu = z.to_vec();
    zu.push(unknown);
    expect_err("unknown in Z", test.test(x, y, &zu), unknown, true)?;
    let mut cands = z.to_vec();
    cands.push(x);
    cands.push(y);
    match test.full_conditional(y, &cands) {
        Ok(_) => Err(format!(
            "{name}: full_conditional with the target among the candidates gave Ok"
        )),
        Err(e) if e.to_string().contains(&y.to_string()) => Ok(()),
        Err(e) => Err(format!(
            "{name}: full_conditional error `{e}` does not name {y}"
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn query_rules() {
        let (x, y) = (Var::g(0, -1), Var::g(0, 0));
        assert!(check_query(x, x, &[]).is_err());
        assert!(check_query(x, y, &[Var::r(-1), Var::r(-1)]).is_err());
        assert!(
            check_query(x, y, &[y])
                .unwrap_err()
                .to_string()
                .contains("g0@0")
        );
        assert!(check_full_conditional_query(y, &[]).is_err());
        assert!(check_full_conditional_query(y, &[x, y]).is_err());
        assert!(check_full_conditional_query(y, &[x, x]).is_err());
        assert!(check_full_conditional_query(y, &[x]).is_ok());
        assert_eq!(fmt_set(&[x, y]), "{g0@-1, g0@0}");
    }
}
