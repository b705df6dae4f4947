//! The settings of the `errors` blocks (`depth N`) → `ErrorSettings`.

use super::render::set_twice;
use super::units;
use crate::diagnostics::Diagnostics;
use crate::model::ErrorSettings;
use crate::source::Span;
use crate::syntax::ast::{self, ErrorSetting};
use std::collections::BTreeMap;

/// Each setting once over all the assembly's `errors` blocks, which add up.
pub fn resolve_error_settings(blocks: &[&ast::Errors], diags: &mut Diagnostics) -> ErrorSettings {
    let mut settings = ErrorSettings::default();
    let mut seen: BTreeMap<&'static str, Span> = BTreeMap::new();
    for setting in blocks.iter().flat_map(|b| &b.settings) {
        let (key, span) = (setting.key(), setting.span());
        if let Some(first) = seen.get(key) {
            diags.push(set_twice(key, span, *first));
            continue;
        }
        seen.insert(key, span);
        match setting {
            ErrorSetting::Depth { value, .. } => match units::positive_count(value, "a depth") {
                Ok(depth) => settings.depth = depth,
                Err(d) => diags.push(d),
            },
        }
    }
    settings
}
