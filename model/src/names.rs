//! Suggestions for a mistyped name: a scenario, a law, a URDF link.

/// ", did you mean `NAME`?" for the one of `names` nearest a mistyped `s`
/// (Jaro–Winkler similarity 0.8 or more), or nothing.
pub fn did_you_mean<'a>(s: &str, names: impl Iterator<Item = &'a str>) -> String {
    names
        .map(|n| (strsim::jaro_winkler(s, n), n))
        .filter(|(d, _)| *d >= 0.8)
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map_or(String::new(), |(_, n)| format!(", did you mean `{n}`?"))
}
