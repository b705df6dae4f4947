//! "Did you mean": the closest known name to a misspelt one.

/// A "did you mean" candidate: the closest name by edit distance, if close.
pub fn suggest<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<String> {
    let limit = (name.chars().count() / 3).max(1);
    candidates
        .into_iter()
        .filter(|c| *c != name)
        .map(|c| (edit_distance(name, c), c))
        .filter(|(d, _)| *d <= limit)
        .min()
        .map(|(_, c)| format!("did you mean `{c}`?"))
}

/// The `n` candidates closest to `name`, nearest first (case aside, so that
/// `s0` is nearest `S0`; ties by name): for an error that lists the known
/// names when none is close enough for [`suggest`].
pub fn nearest<'a>(name: &str, candidates: &'a [String], n: usize) -> Vec<&'a str> {
    let lower = name.to_lowercase();
    let mut ranked: Vec<(usize, &str)> = candidates
        .iter()
        .map(|c| (edit_distance(&lower, &c.to_lowercase()), c.as_str()))
        .collect();
    ranked.sort();
    ranked.into_iter().take(n).map(|(_, c)| c).collect()
}

/// The name a "did you mean" help proposes, read back from its text (an
/// editor offers it as a fix).
pub fn suggested_name(help: &str) -> Option<&str> {
    help.strip_prefix("did you mean `")?.strip_suffix("`?")
}

/// Edit distance where swapping two neighbours counts once (`prat` is one
/// edit from `part`).
fn edit_distance(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.chars().collect();
    let b: Vec<char> = b.chars().collect();
    let mut d = vec![vec![0usize; b.len() + 1]; a.len() + 1];
    for (i, row) in d.iter_mut().enumerate() {
        row[0] = i;
    }
    for (j, cell) in d[0].iter_mut().enumerate() {
        *cell = j;
    }
    for i in 1..=a.len() {
        for j in 1..=b.len() {
            let cost = usize::from(a[i - 1] != b[j - 1]);
            let mut best = (d[i - 1][j] + 1)
                .min(d[i][j - 1] + 1)
                .min(d[i - 1][j - 1] + cost);
            if i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1] {
                best = best.min(d[i - 2][j - 2] + 1);
            }
            d[i][j] = best;
        }
    }
    d[a.len()][b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn suggests_close_names_only() {
        assert_eq!(
            suggest("pge", ["peg", "hole", "tip"]),
            Some("did you mean `peg`?".into())
        );
        assert_eq!(suggest("screwdriver", ["peg", "hole"]), None);
        assert_eq!(edit_distance("kitten", "sitting"), 3);
        assert_eq!(
            suggest("prat", ["part", "step"]),
            Some("did you mean `part`?".into())
        );
    }

    #[test]
    fn nearest_ranks_every_candidate_case_aside() {
        let states: Vec<String> = ["S0", "S1", "S10", "E0"].map(String::from).into();
        assert_eq!(nearest("s1", &states, 2), ["S1", "S0"]);
        assert_eq!(nearest("E00", &states, 3), ["E0", "S0", "S10"]);
        assert_eq!(nearest("x", &states, 9).len(), 4);
    }
}
