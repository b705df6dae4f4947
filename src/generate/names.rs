//! The names of error states (docs/language.md#names-of-error-states).

use super::error_state::ErrorState;
use crate::graph::lattice::Lattice;
use std::collections::BTreeMap;

/// The names of `errors`, the states one depth made, in order. `earlier`
/// holds the names of the error states before them, which a chained
/// state's name starts with.
///
/// `wrong_location(left)`; where one rule makes several errors of a step,
/// the shortest of these that is unique: with the site
/// (`wrong_location(left)@back.r2`), with the state it was made in
/// (`wrong_location(right) in screw_left`), with both, else numbered
/// (`quarter_turn(insert)#2`). A chained state is named after the error
/// state it was made in: `omission(left) + wrong_location(right)`, which
/// already names where it was made.
pub(super) fn error_names(
    lattice: &Lattice,
    errors: &[ErrorState],
    earlier: &[String],
) -> Vec<String> {
    let n = lattice.states.len();
    let options: Vec<[String; 4]> = errors
        .iter()
        .map(|e| {
            let first = &e.causes[0];
            let c = &first.cause;
            let rule = c.rule.rsplit('.').next().unwrap_or(&c.rule);
            let base = match first.from.checked_sub(n) {
                Some(parent) => format!("{} + {rule}({})", earlier[parent], c.step),
                None => format!("{rule}({})", c.step),
            };
            let sited = match &c.site {
                Some(site) => format!("{base}@{site}"),
                None => base.clone(),
            };
            match lattice.states.get(first.from) {
                Some(from) => [
                    base.clone(),
                    sited.clone(),
                    format!("{base} in {}", from.name),
                    format!("{sited} in {}", from.name),
                ],
                None => [base, sited.clone(), sited.clone(), sited],
            }
        })
        .collect();
    // How often each form of name occurs, per form.
    let mut uses: [BTreeMap<&str, usize>; 4] = Default::default();
    for names in &options {
        for (k, name) in names.iter().enumerate() {
            *uses[k].entry(name).or_default() += 1;
        }
    }
    let mut numbered: BTreeMap<&str, usize> = BTreeMap::new();
    let mut out: Vec<String> = Vec::with_capacity(errors.len());
    for names in &options {
        let unique = (0..4).find(|&k| uses[k][names[k].as_str()] == 1);
        let name = match unique {
            Some(k) => names[k].clone(),
            None => {
                // Same rule, step, site and state: number them in order.
                let k = numbered.entry(&names[3]).or_default();
                *k += 1;
                format!("{}#{k}", names[0])
            }
        };
        out.push(name);
    }
    out
}
