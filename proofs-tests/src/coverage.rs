//! Coverage guards: named counters that a property increments for each regime it meets
//! (non-minimal latents present, r_t ∈ S_t, policy edges, separated and connected answers, …)
//! and checks at the end, so that a property cannot pass because a regime never occurred.
//!
//! The minimum counts scale with the case count: [`Coverage::require`] takes, for every
//! counter, the smallest *fraction* of the cases run (at least 1 hit in any case), so a run
//! with `PROPTEST_CASES=20000` asks for proportionally more and a short run for less. The
//! fractions used by the suites are about half the rates measured on the default seed, so
//! they fail only when a generator or a property stops reaching a regime.
//!
//! ```
//! use adacred_proofs_tests::coverage::Coverage;
//! let c = Coverage::new("demo");
//! for i in 0..10 {
//!     c.case();
//!     if i % 2 == 0 {
//!         c.hit("even");
//!     }
//! }
//! assert_eq!(c.get("even"), 5);
//! c.require(&[("even", 0.4)]); // 5 ≥ max(1, 0.4 · 10)
//! ```

use std::collections::BTreeMap;
use std::sync::Mutex;

/// A set of named counters plus the number of cases seen.
#[derive(Debug)]
pub struct Coverage {
    name: &'static str,
    counts: Mutex<BTreeMap<&'static str, u64>>,
}

impl Coverage {
    /// Empty counters for the property `name` (printed with the counts).
    pub fn new(name: &'static str) -> Self {
        Coverage {
            name,
            counts: Mutex::new(BTreeMap::new()),
        }
    }

    /// Counts one case (call once per generated input).
    pub fn case(&self) {
        self.add("cases", 1);
    }

    /// Counts one occurrence of `key`.
    pub fn hit(&self, key: &'static str) {
        self.add(key, 1);
    }

    /// Counts one occurrence of `key` when `cond` holds; returns `cond`.
    pub fn hit_if(&self, key: &'static str, cond: bool) -> bool {
        if cond {
            self.add(key, 1);
        }
        cond
    }

    /// Adds `n` to `key`.
    pub fn add(&self, key: &'static str, n: u64) {
        let mut c = self.counts.lock().unwrap_or_else(|e| e.into_inner());
        *c.entry(key).or_insert(0) += n;
    }

    /// The count of `key` (0 if never hit).
    pub fn get(&self, key: &'static str) -> u64 {
        let c = self.counts.lock().unwrap_or_else(|e| e.into_inner());
        c.get(key).copied().unwrap_or(0)
    }

    /// Prints every counter on one line (shown by `cargo test -- --nocapture`).
    pub fn print(&self) {
        let c = self.counts.lock().unwrap_or_else(|e| e.into_inner());
        let parts: Vec<String> = c.iter().map(|(k, v)| format!("{k} {v}")).collect();
        println!("coverage of {}: {}", self.name, parts.join(", "));
    }

    /// Prints the counters and panics unless every `(key, fraction)` has a count of at least
    /// `max(1, ⌈fraction · cases⌉)`.
    ///
    /// # Panics
    /// When a regime occurred fewer times than required (naming every such counter).
    pub fn require(&self, mins: &[(&'static str, f64)]) {
        self.print();
        let cases = self.get("cases");
        let low: Vec<String> = mins
            .iter()
            .filter_map(|&(k, f)| {
                let need = ((f * cases as f64).ceil() as u64).max(1);
                let have = self.get(k);
                (have < need).then(|| format!("{k}: {have} < {need}"))
            })
            .collect();
        assert!(
            low.is_empty(),
            "coverage of {} over {cases} cases is too low: {}",
            self.name,
            low.join("; ")
        );
    }

    /// Panics unless `key` was hit at most `max` times (bounded rejections).
    ///
    /// # Panics
    /// When the count exceeds `max`.
    pub fn at_most(&self, key: &'static str, max: u64) {
        let have = self.get(key);
        assert!(
            have <= max,
            "{}: {key} occurred {have} times, at most {max} allowed",
            self.name
        );
    }
}
