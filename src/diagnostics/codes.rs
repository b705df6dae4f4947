//! The registry of diagnostic codes. Every code has a long explanation in
//! `docs/codes/NAME.md`, compiled in, which `asmc explain` prints.

use std::fmt;

/// A stable diagnostic code, shown as `asm::NAME`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Code(pub &'static str);

impl fmt::Display for Code {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "asm::{}", self.0)
    }
}

macro_rules! codes {
    ($($konst:ident = $name:literal;)*) => {
        $(pub const $konst: Code = Code($name);)*

        /// Every code with its explanation, in declaration order.
        pub const ALL: &[(Code, &str)] = &[
            $(($konst, include_str!(concat!("../../docs/codes/", $name, ".md"))),)*
        ];
    };
}

codes! {
    // syntax
    SYNTAX_ERROR = "syntax-error";
    INVALID_ESCAPE = "invalid-escape";
    NUMBER_OUT_OF_RANGE = "number-out-of-range";
    NESTING_TOO_DEEP = "nesting-too-deep";
    NAME_TOO_LONG = "name-too-long";
    BIDI_CONTROL = "bidi-control";
    NOT_UTF8 = "not-utf8";
    WRONG_FILE_KIND = "wrong-file-kind";
    // imports
    USE_MISSING = "use-missing";
    USE_CYCLE = "use-cycle";
    OUTSIDE_PROJECT = "outside-project";
    // names
    DUPLICATE_NAME = "duplicate-name";
    DUPLICATE_SETTING = "duplicate-setting";
    UNKNOWN_PART = "unknown-part";
    UNKNOWN_MOUNT = "unknown-mount";
    UNKNOWN_STEP = "unknown-step";
    UNKNOWN_RULE = "unknown-rule";
    UNKNOWN_PARAM = "unknown-param";
    UNKNOWN_NAME = "unknown-name";
    UNKNOWN_CAMERA = "unknown-camera";
    INDEX_OUT_OF_RANGE = "index-out-of-range";
    // parts and geometry
    MISSING_GEOMETRY = "missing-geometry";
    DUPLICATE_GEOMETRY = "duplicate-geometry";
    INVALID_SIZE = "invalid-size";
    ZERO_FACING = "zero-facing";
    MESH_MISSING = "mesh-missing";
    MESH_UNREADABLE = "mesh-unreadable";
    MESH_UNSUPPORTED = "mesh-unsupported";
    MESH_TOO_LARGE = "mesh-too-large";
    MESH_NODE = "mesh-node";
    TOO_MANY_INSTANCES = "too-many-instances";
    BAD_MATERIAL = "bad-material";
    TEXTURE_MISSING = "texture-missing";
    TEXTURE_UNSUPPORTED = "texture-unsupported";
    // mounting and steps
    UNKNOWN_KIND = "unknown-kind";
    MOUNT_OFF_SURFACE = "mount-off-surface";
    IMPLAUSIBLE_SIZE = "implausible-size";
    STEP_WITHOUT_ERRORS = "step-without-errors";
    PARTS_INTERPENETRATE = "parts-interpenetrate";
    KINDS_DO_NOT_FIT = "kinds-do-not-fit";
    CONNECTOR_REVERSED = "connector-reversed";
    MISSING_START = "missing-start";
    AFTER_CYCLE = "after-cycle";
    MOUNTED_TWICE = "mounted-twice";
    NEVER_MOUNTED = "never-mounted";
    OCCUPIED_TWICE = "occupied-twice";
    TARGET_NOT_PLACED = "target-not-placed";
    EMPTY_STEP = "empty-step";
    // rules
    WRONG_UNIT = "wrong-unit";
    TYPE_MISMATCH = "type-mismatch";
    UNKNOWN_FUNCTION = "unknown-function";
    WRONG_ARITY = "wrong-arity";
    UNKNOWN_ARGUMENT = "unknown-argument";
    BAD_RANGE = "bad-range";
    UNUSED_PARAM = "unused-param";
    UNKNOWN_PLACEHOLDER = "unknown-placeholder";
    RULE_ACTION = "rule-action";
    // render settings
    BAD_SPLIT = "bad-split";
    BAD_RENDER_SETTING = "bad-render-setting";
}

/// The code named `asm::NAME` or `NAME`, with its explanation.
/// The first line of a code's explanation that is not its heading: what
/// `asmc explain --list` and SARIF rule descriptions show.
pub fn summary(text: &str) -> &str {
    text.lines()
        .find(|l| !l.starts_with('#') && !l.trim().is_empty())
        .unwrap_or("")
        .trim()
}

pub fn lookup(name: &str) -> Option<(Code, &'static str)> {
    let bare = name.strip_prefix("asm::").unwrap_or(name);
    ALL.iter().copied().find(|(code, _)| code.0 == bare)
}
