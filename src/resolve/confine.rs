//! Where the paths written in source files (`use`, `mesh`, `backgrounds`,
//! a material's images) may lead: inside the project directory, unless the user allows more.
//! A file someone else wrote (a pull request checked in CI) must not make
//! asmc read, or point a renderer at, files elsewhere on the machine.

use crate::diagnostics::{codes, Diagnostic};
use crate::source::Span;
use std::path::{Component, Path, PathBuf};

/// A file of this name marks its folder as the project directory of every
/// source below it (its content is ignored).
pub const PROJECT_MARKER: &str = "asmc.project";

/// How sources are loaded.
#[derive(Debug, Clone, Copy, Default)]
pub struct LoadOptions {
    /// Let paths leave the project directory (`--allow-outside`).
    pub allow_outside: bool,
}

/// The directory paths must stay in; `None` when they may go anywhere.
#[derive(Debug, Clone)]
pub struct Reach {
    root: Option<PathBuf>,
}

/// Why a path was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outside {
    Absolute,
    ClimbsOut,
    Symlink,
}

impl Reach {
    /// The reach of a load that starts at `root_file`.
    pub fn for_root(root_file: &Path, options: &LoadOptions) -> Reach {
        Reach {
            root: (!options.allow_outside).then(|| project_dir(root_file)),
        }
    }

    /// `from_dir.join(written)`, or why it leaves the project. The lexical
    /// test comes first, so that whether a file outside exists is never
    /// revealed; then the real path, which catches symbolic links.
    pub fn resolve(&self, from_dir: &Path, written: &str) -> Result<PathBuf, Outside> {
        let joined = from_dir.join(written);
        let Some(root) = &self.root else {
            return Ok(joined);
        };
        if !lexical(&real_dir(from_dir).join(written)).starts_with(root) {
            return Err(if Path::new(written).has_root() {
                Outside::Absolute
            } else {
                Outside::ClimbsOut
            });
        }
        if leaves(root, &joined, 0) {
            Err(Outside::Symlink)
        } else {
            Ok(joined)
        }
    }
}

/// Whether the real place of `path` is outside `root`. A missing file is
/// judged by where it would be (its nearest existing folder, or where a
/// dangling link points), so that a missing file behind a link out answers
/// as an existing one does: the answer must not tell whether files exist
/// outside the project.
fn leaves(root: &Path, path: &Path, hops: usize) -> bool {
    if let Ok(real) = std::fs::canonicalize(path) {
        return !real.starts_with(root);
    }
    if let Ok(target) = std::fs::read_link(path) {
        let base = real_dir(path.parent().unwrap_or(Path::new("")));
        let target = lexical(&base.join(target));
        // A chain longer than the kernel follows is refused as well.
        return hops >= 40 || !target.starts_with(root) || leaves(root, &target, hops + 1);
    }
    let mut dir = path.parent();
    while let Some(d) = dir {
        if let Ok(real) = std::fs::canonicalize(if d.as_os_str().is_empty() {
            Path::new(".")
        } else {
            d
        }) {
            return !real.starts_with(root);
        }
        dir = d.parent();
    }
    false
}

impl Outside {
    /// The diagnostic for `written` (a `what` path) refused at `span`.
    pub fn diagnostic(self, what: &str, written: &str, span: Span) -> Diagnostic {
        let label = match self {
            Outside::Absolute => "an absolute path",
            Outside::ClimbsOut => "`..` climbs out of the project",
            Outside::Symlink => "a symbolic link leads out of the project",
        };
        Diagnostic::error(
            codes::OUTSIDE_PROJECT,
            span,
            format!("{what} `{written}` leaves the project directory"),
        )
        .label(label)
        .help(format!(
            "keep the file inside the project: the folder of the file given on the command line, \
             or the nearest folder above it with an `{PROJECT_MARKER}` file; \
             `--allow-outside` lifts the restriction"
        ))
    }
}

/// The project directory of `root_file`: the nearest folder at or above
/// the file's own that holds the marker, else the file's folder.
pub fn project_dir(root_file: &Path) -> PathBuf {
    let dir = real_dir(root_file.parent().unwrap_or(Path::new("")));
    dir.ancestors()
        .find(|d| d.join(PROJECT_MARKER).is_file())
        .map(Path::to_path_buf)
        .unwrap_or(dir)
}

/// The real path of a folder; lexically cleaned when it does not exist
/// (text checked from memory under a made-up name).
fn real_dir(dir: &Path) -> PathBuf {
    let dir = if dir.as_os_str().is_empty() {
        Path::new(".")
    } else {
        dir
    };
    std::fs::canonicalize(dir)
        .unwrap_or_else(|_| lexical(&std::path::absolute(dir).unwrap_or(dir.to_path_buf())))
}

/// `path` with `.` and `..` folded away, without asking the file system.
fn lexical(path: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in path.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                out.pop();
            }
            other => out.push(other),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn confined(dir: &Path) -> Reach {
        Reach::for_root(&dir.join("main.asm"), &LoadOptions::default())
    }

    #[test]
    fn paths_inside_pass_and_the_rest_is_refused_with_its_reason() {
        let tmp = tempfile::tempdir().unwrap();
        let proj = tmp.path().join("proj");
        std::fs::create_dir_all(proj.join("meshes")).unwrap();
        let reach = confined(&proj);
        assert!(reach.resolve(&proj, "meshes/a.stl").is_ok());
        assert!(reach.resolve(&proj.join("meshes"), "../b.stl").is_ok());
        assert!(reach.resolve(&proj, "meshes/../../proj/c.stl").is_ok());
        assert_eq!(reach.resolve(&proj, "../x.stl"), Err(Outside::ClimbsOut));
        assert_eq!(
            reach.resolve(&proj, "meshes/../../x.stl"),
            Err(Outside::ClimbsOut)
        );
        assert_eq!(reach.resolve(&proj, "/etc/passwd"), Err(Outside::Absolute));
        let anywhere = Reach::for_root(
            &proj.join("main.asm"),
            &LoadOptions {
                allow_outside: true,
            },
        );
        assert_eq!(
            anywhere.resolve(&proj, "../x.stl"),
            Ok(proj.join("../x.stl"))
        );
    }

    #[cfg(unix)]
    #[test]
    fn a_symbolic_link_out_is_refused() {
        let tmp = tempfile::tempdir().unwrap();
        let proj = tmp.path().join("proj");
        std::fs::create_dir(&proj).unwrap();
        std::fs::write(tmp.path().join("secret.stl"), b"x").unwrap();
        std::os::unix::fs::symlink(tmp.path().join("secret.stl"), proj.join("link.stl")).unwrap();
        std::os::unix::fs::symlink(tmp.path(), proj.join("up")).unwrap();
        let reach = confined(&proj);
        assert_eq!(reach.resolve(&proj, "link.stl"), Err(Outside::Symlink));
        assert_eq!(reach.resolve(&proj, "up/secret.stl"), Err(Outside::Symlink));
        // A missing file out there answers the same: no existence oracle.
        assert_eq!(
            reach.resolve(&proj, "up/missing.stl"),
            Err(Outside::Symlink)
        );
        assert_eq!(
            reach.resolve(&proj, "up/no/such/dir.stl"),
            Err(Outside::Symlink)
        );
        std::os::unix::fs::symlink(tmp.path().join("gone.stl"), proj.join("dangling.stl")).unwrap();
        assert_eq!(reach.resolve(&proj, "dangling.stl"), Err(Outside::Symlink));
        // A missing file inside is for the caller to report as missing.
        assert!(reach.resolve(&proj, "missing.stl").is_ok());
        // A link that stays inside is fine.
        std::fs::write(proj.join("real.stl"), b"x").unwrap();
        std::os::unix::fs::symlink(proj.join("real.stl"), proj.join("alias.stl")).unwrap();
        assert!(reach.resolve(&proj, "alias.stl").is_ok());
    }

    #[test]
    fn the_marker_widens_the_project_to_its_folder() {
        let tmp = tempfile::tempdir().unwrap();
        let top = tmp.path().join("top");
        let sub = top.join("tests/case");
        std::fs::create_dir_all(&sub).unwrap();
        let real_sub = std::fs::canonicalize(&sub).unwrap();
        assert_eq!(project_dir(&sub.join("a.asm")), real_sub);
        std::fs::write(top.join(PROJECT_MARKER), "").unwrap();
        let real_top = std::fs::canonicalize(&top).unwrap();
        assert_eq!(project_dir(&sub.join("a.asm")), real_top);
        assert!(confined(&sub).resolve(&sub, "../../pack.rules").is_ok());
        assert_eq!(
            confined(&sub).resolve(&sub, "../../../pack.rules"),
            Err(Outside::ClimbsOut)
        );
    }
}
