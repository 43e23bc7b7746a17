//! Names a user types (a CI test, a correction, a grid value): separator- and case-insensitive
//! matching, aliases from other libraries, and a "did you mean" for typos.
//!
//! The typo distance is the optimal-string-alignment edit distance (Levenshtein with adjacent
//! transpositions; Damerau 1964), the measure clap and cargo use for their suggestions.

/// `s` lowercased with every `-`, `_`, space and en dash removed, so `Fisher_Z`, `fisher-z` and
/// `fisherz` compare equal (the key the lookups of this module use).
///
/// ```
/// use adacred_causal::suggest::name_key;
/// assert_eq!(name_key(" Nonlinear_Additive "), name_key("nonlinear-additive"));
/// assert_eq!(name_key("fdr_bh"), "fdrbh");
/// ```
pub fn name_key(s: &str) -> String {
    s.trim()
        .chars()
        .filter(|c| !matches!(c, '-' | '_' | ' ' | '–'))
        .flat_map(char::to_lowercase)
        .collect()
}

/// The edit distance between `a` and `b` in characters: insertions, deletions, substitutions
/// and swaps of two adjacent characters each cost 1 (optimal string alignment).
///
/// # Complexity
/// O(|a| · |b|) time, O(|b|) memory.
///
/// ```
/// use adacred_causal::suggest::edit_distance;
/// assert_eq!(edit_distance("holm", "hlom"), 1);
/// assert_eq!(edit_distance("rcit", "kci"), 2);
/// assert_eq!(edit_distance("", "by"), 2);
/// ```
pub fn edit_distance(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.chars().collect();
    let b: Vec<char> = b.chars().collect();
    // three rows of the dynamic programme: i − 2, i − 1, i
    let mut prev2: Vec<usize> = vec![0; b.len() + 1];
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    let mut cur = vec![0; b.len() + 1];
    for i in 1..=a.len() {
        cur[0] = i;
        for j in 1..=b.len() {
            let sub = usize::from(a[i - 1] != b[j - 1]);
            let mut v = (prev[j] + 1).min(cur[j - 1] + 1).min(prev[j - 1] + sub);
            if i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1] {
                v = v.min(prev2[j - 2] + 1);
            }
            cur[j] = v;
        }
        std::mem::swap(&mut prev2, &mut prev);
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[b.len()]
}

/// The candidate closest to `input` by [`edit_distance`] on [`name_key`]s, if it is close
/// enough to be a typo: at most 1 edit for keys of up to 4 characters, else at most a third of
/// the longer key's length. Ties go to the earlier candidate.
///
/// ```
/// use adacred_causal::suggest::closest;
/// let names = ["none", "bonferroni", "holm", "bh", "by"];
/// assert_eq!(closest("bonferoni", names), Some("bonferroni"));
/// assert_eq!(closest("Hlom", names), Some("holm"));
/// assert_eq!(closest("xyz", names), None);
/// ```
pub fn closest<'a>(input: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    let key = name_key(input);
    if key.is_empty() {
        return None;
    }
    candidates
        .into_iter()
        .map(|c| {
            let ck = name_key(c);
            let limit = if key.len().max(ck.len()) <= 4 {
                1
            } else {
                key.chars().count().max(ck.chars().count()) / 3
            };
            (edit_distance(&key, &ck), limit, c)
        })
        .filter(|(d, limit, _)| d <= limit)
        .min_by_key(|(d, _, _)| *d)
        .map(|(_, _, c)| c)
}

/// The details of [`crate::CausalError::UnknownName`]: a name that is none of the accepted ones.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnknownName {
    /// Parameter name as the user writes it (`test`, `correction`).
    pub name: &'static str,
    /// The name given.
    pub value: String,
    /// The accepted names, in words.
    pub allowed: String,
    /// A "did you mean …?" (or "… is not implemented; did you mean …?"), if any.
    pub suggestion: Option<String>,
}

impl std::fmt::Display for UnknownName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "parameter `{}` = {}: ", self.name, self.value)?;
        match &self.suggestion {
            Some(s) => write!(f, "{s} Allowed: {}.", self.allowed),
            None => write!(f, "allowed {}", self.allowed),
        }
    }
}

impl UnknownName {
    /// The error of an unknown `value` of parameter `name`.
    pub(crate) fn error(
        name: &'static str,
        value: &str,
        allowed: String,
        suggestion: Option<String>,
    ) -> crate::CausalError {
        crate::CausalError::UnknownName(Box::new(UnknownName {
            name,
            value: value.to_string(),
            allowed,
            suggestion,
        }))
    }
}

/// Looks `s` up among `names` (canonical name, value), then `aliases` (other libraries'
/// spellings, matched by [`name_key`]); on a miss, the hint of `not_implemented` whose key
/// matches, else a "did you mean" for the closest name or alias.
pub(crate) fn lookup<T: Copy>(
    s: &str,
    names: &[(&'static str, T)],
    aliases: &[(&'static str, T)],
    not_implemented: &[(&'static str, &'static str)],
    canonical: impl Fn(T) -> &'static str,
) -> std::result::Result<T, Option<String>> {
    let key = name_key(s);
    if let Some((_, v)) = names
        .iter()
        .chain(aliases)
        .find(|(n, _)| name_key(n) == key)
    {
        return Ok(*v);
    }
    if let Some((_, hint)) = not_implemented.iter().find(|(n, _)| name_key(n) == key) {
        return Err(Some((*hint).to_string()));
    }
    let all: Vec<(&'static str, T)> = names.iter().chain(aliases).copied().collect();
    let near = closest(s, all.iter().map(|(n, _)| *n))
        .and_then(|n| all.iter().find(|(m, _)| *m == n))
        .map(|(_, v)| format!("did you mean {}?", canonical(*v)));
    Err(near)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edit_distance_counts_insertions_deletions_substitutions_and_swaps() {
        assert_eq!(edit_distance("kitten", "sitting"), 3);
        assert_eq!(edit_distance("fisherz", "fisher"), 1);
        assert_eq!(edit_distance("ab", "ba"), 1);
        assert_eq!(edit_distance("abc", "abc"), 0);
        assert_eq!(edit_distance("ca", "abc"), 3);
        assert_eq!(edit_distance("g²", "g2"), 1);
    }

    #[test]
    fn closest_refuses_far_names_and_short_keys_need_one_edit() {
        let tests = ["fisher-z", "student-t", "g2", "rcit"];
        assert_eq!(closest("fisher", tests), Some("fisher-z"));
        assert_eq!(closest("studnet-t", tests), Some("student-t"));
        assert_eq!(closest("g3", tests), Some("g2"));
        assert_eq!(closest("rcitt", tests), Some("rcit"));
        assert_eq!(closest("kci", tests), None);
        assert_eq!(closest("", tests), None);
        assert_eq!(closest("lasso", tests), None);
    }
}
