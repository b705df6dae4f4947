//! IndustReal's assembly-state classes and the build's states they mean.
//!
//! IndustReal names a state by an 11-bit code, one bit per component in its
//! fixed order; a build whose parts are declared in that order (the toy
//! car) has the code as every state's presence vector in `runtime.json`.
//! A code says only which parts are present, so an error state with a
//! correct state's parts (a part on the wrong way round) has the same code:
//! a code means the correct state, never an error state.

use crate::import::ImportError;
use crate::runtime::tables::{ClassKind, RuntimeTables};
use std::collections::BTreeMap;

/// IndustReal's ASD classes 1 to 22 (class 0 is the background, 23 the
/// error state), as its PSR scripts (`PSR/psr_utils.py`) list them.
pub const CLASS_CODES: [&str; 22] = [
    "10000000000",
    "10010010000",
    "10010100000",
    "10010110000",
    "11100000000",
    "11110010000",
    "11110100000",
    "11110110000",
    "11110111100",
    "11110111110",
    "11110110001",
    "11110111101",
    "11110111111",
    "11110101111",
    "11110011111",
    "11110011110",
    "11110101110",
    "11100001110",
    "11101101110",
    "11101011110",
    "11101111110",
    "11101111111",
];

const ERROR_CLASS: i64 = 23;
/// The name of IndustReal's error class.
pub const ERROR_NAME: &str = "error_state";
const CODE_BITS: usize = 11;
/// The toy car's part instances (examples/toy_car), declared in the order
/// of IndustReal's components: the bit order of a code.
const TOY_CAR_PARTS: [&str; CODE_BITS] = [
    "base",
    "front_chassis",
    "front_chassis_pin",
    "rear_chassis",
    "short_rear_chassis",
    "front_rear_chassis_pin",
    "rear_rear_chassis_pin",
    "front_bracket",
    "front_bracket_screw",
    "front_wheel_assembly",
    "rear_wheel_assembly",
];

/// A warning when the build's parts are not the toy car's in IndustReal's
/// order: any 11-part build fits the codes' width, and the drawer has 11
/// parts too, so a wrong `--build` would map codes to meaningless states.
pub fn parts_note(tables: &RuntimeTables) -> Option<String> {
    let differ: Vec<String> = tables
        .parts
        .iter()
        .zip(TOY_CAR_PARTS)
        .enumerate()
        .filter(|(_, (have, want))| have.as_str() != *want)
        .map(|(bit, (have, want))| format!("bit {} is `{have}`, not `{want}`", bit + 1))
        .collect();
    if differ.is_empty() {
        return None;
    }
    Some(format!(
        "the parts of `{}` are not the toy car's in IndustReal's order ({}{}); each code's bits are read \
         in the build's part order, so check the mapping below (the toy car is examples/toy_car/toy_car.asm)",
        tables.assembly,
        differ.iter().take(3).cloned().collect::<Vec<_>>().join(", "),
        if differ.len() > 3 {
            format!(" and {} more", differ.len() - 3)
        } else {
            String::new()
        }
    ))
}

/// What an IndustReal category stands for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Category {
    Code(String),
    ErrorState,
    /// Neither a state code nor the error state (the background, or an id
    /// IndustReal does not have): `id` and name as the file gives them.
    Other(i64, String),
}

fn is_code(name: &str) -> bool {
    name.len() == CODE_BITS && name.bytes().all(|b| b == b'0' || b == b'1')
}

/// A category by its name when the name is a code or `error_state`, else by
/// its id in IndustReal's class table.
pub fn category(id: i64, name: &str) -> Category {
    if is_code(name) {
        return Category::Code(name.to_string());
    }
    if name == ERROR_NAME {
        return Category::ErrorState;
    }
    if id == ERROR_CLASS {
        return Category::ErrorState;
    }
    usize::try_from(id)
        .ok()
        .and_then(|i| i.checked_sub(1))
        .and_then(|i| CLASS_CODES.get(i))
        .map_or_else(
            || Category::Other(id, name.to_string()),
            |c| Category::Code(c.to_string()),
        )
}

/// Codes to the build's classes.
pub struct CodeMap {
    /// Every class with that presence vector, in class order.
    by_code: BTreeMap<String, Vec<usize>>,
    correct: Vec<bool>,
}

impl CodeMap {
    pub fn new(tables: &RuntimeTables) -> Result<CodeMap, ImportError> {
        if tables.parts.len() != CODE_BITS {
            return Err(ImportError::Build(format!(
                "the build of `{}` has {} part instances; IndustReal's state codes have one bit for each of \
                 its {CODE_BITS} components, in its order (build examples/toy_car/toy_car.asm, which declares them so)",
                tables.assembly,
                tables.parts.len()
            )));
        }
        let mut by_code: BTreeMap<String, Vec<usize>> = BTreeMap::new();
        for class in &tables.classes {
            let code: String = class
                .present
                .iter()
                .map(|&p| if p == 0 { '0' } else { '1' })
                .collect();
            by_code.entry(code).or_default().push(class.index);
        }
        let correct = tables
            .classes
            .iter()
            .map(|c| c.kind == ClassKind::Correct)
            .collect();
        Ok(CodeMap { by_code, correct })
    }

    /// The class a code means: the first correct class, in class order, with
    /// that presence vector.
    pub fn class_of(&self, code: &str) -> Option<usize> {
        self.states_of(code)
            .iter()
            .copied()
            .find(|&c| self.correct[c])
    }

    /// Every class, correct or error, with that presence vector.
    pub fn states_of(&self, code: &str) -> &[usize] {
        self.by_code.get(code).map_or(&[], Vec::as_slice)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_win_over_ids_and_ids_follow_industreals_table() {
        assert_eq!(
            category(3, "11110111111"),
            Category::Code("11110111111".into())
        );
        assert_eq!(category(5, "state 5"), Category::Code("11100000000".into()));
        assert_eq!(category(22, ""), Category::Code("11101111111".into()));
        assert_eq!(category(23, "x"), Category::ErrorState);
        assert_eq!(category(7, "error_state"), Category::ErrorState);
        assert_eq!(
            category(0, "background"),
            Category::Other(0, "background".into())
        );
        assert_eq!(category(-4, "1"), Category::Other(-4, "1".into()));
        assert_eq!(category(24, ""), Category::Other(24, String::new()));
    }
}
