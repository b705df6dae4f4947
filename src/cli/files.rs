//! Expanding the FILES arguments: plain paths, directories and globs, and
//! reading `-` (standard input).

use std::path::PathBuf;

/// Every file named by `args`, in order, each once. A directory stands for
/// the `.asm` and `.rules` files below it. A pattern that matches nothing
/// is an error: it is almost always a typo.
pub fn expand(args: &[String]) -> Result<Vec<PathBuf>, String> {
    let mut out: Vec<PathBuf> = Vec::new();
    for arg in args {
        let path = PathBuf::from(arg);
        let found: Vec<PathBuf> = if path.is_dir() {
            asmc::input::files_under(&path, &["asm", "rules"])
                .map_err(|e| format!("cannot read `{arg}`: {e}"))?
        } else if path.exists() || !has_glob(arg) {
            vec![path]
        } else {
            matches(arg)?
        };
        if found.is_empty() {
            return Err(format!("no .asm or .rules file matches `{arg}`"));
        }
        for f in found {
            if !out.contains(&f) {
                out.push(f);
            }
        }
    }
    Ok(out)
}

/// Standard input (`-`), up to the size of the largest source file.
pub fn read_stdin() -> std::io::Result<Vec<u8>> {
    let cap = asmc::resolve::MAX_SOURCE_BYTES;
    asmc::input::read_capped_from(std::io::stdin().lock(), cap, 0).map_err(|e| match e {
        asmc::input::ReadError::TooLarge { .. } => std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("larger than {} MiB; no source file is this big", cap >> 20),
        ),
        asmc::input::ReadError::Io(e) => e,
    })
}

/// Whether the FILES arguments are `-` alone (standard input); `-` beside
/// other files is an error.
pub fn is_stdin(args: &[String]) -> Result<bool, String> {
    match args {
        [one] if one == "-" => Ok(true),
        many if many.iter().any(|f| f == "-") => {
            Err("`-` (standard input) must be the only file".to_string())
        }
        _ => Ok(false),
    }
}

fn has_glob(arg: &str) -> bool {
    arg.contains(['*', '?', '['])
}

fn matches(pattern: &str) -> Result<Vec<PathBuf>, String> {
    let paths = glob::glob(pattern).map_err(|e| format!("bad pattern `{pattern}`: {e}"))?;
    let mut v: Vec<PathBuf> = paths
        .filter_map(Result::ok)
        .filter(|p| p.is_file())
        .collect();
    v.sort();
    Ok(v)
}
