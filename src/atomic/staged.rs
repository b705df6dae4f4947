//! A directory of outputs replaced as a whole. Everything is written into
//! a staging folder beside the target (`.NAME.asmc-stage-PID`); `commit`
//! swaps the two folders in one step (`renameat2(RENAME_EXCHANGE)` on
//! Linux), so that whoever reads the target sees the previous complete
//! outputs or the new complete ones, never a mix, even when the writer is
//! killed.
//!
//! Files in the target that the previous run did not write (the user's
//! own, a renderer's images) are hard-linked into the staging folder
//! before the swap, so they stay where they were; what the previous run
//! wrote is removed with the old folder. A run killed half-way leaves its
//! staging folder, which the next run into the same target tidies up.

use std::collections::BTreeSet;
use std::io::Write;
use std::path::{Component, Path, PathBuf};

/// Inside a staging folder until just before the swap: a folder that holds
/// it was never complete.
const MARKER: &str = ".asmc-staging";
const STAGE_INFIX: &str = ".asmc-stage-";

/// Which files of an output folder a run of the same command wrote there.
#[derive(Clone, Copy)]
pub struct Owned {
    /// Their relative paths, read from the folder (from its manifest, say).
    pub list: fn(&Path) -> BTreeSet<String>,
    /// The file `list` reads, if any: removed last when a folder is
    /// emptied, so that a run killed meanwhile leaves it readable.
    pub record: Option<&'static str>,
}

pub struct StagedDir {
    target: PathBuf,
    staging: PathBuf,
    /// Locked while this run lives (`STAGING.lock`): the lock, not the pid,
    /// tells another run whether the staging folder is abandoned.
    lock: Option<(PathBuf, std::fs::File)>,
    owned: Owned,
    written: BTreeSet<String>,
    committed: bool,
}

/// What `commit` could not tidy away.
#[derive(Debug)]
pub struct Committed {
    /// The previous folder, still holding files that appeared in the
    /// target during the run and clash with new outputs (rare; kept rather
    /// than deleted).
    pub kept: Option<PathBuf>,
}

fn invalid(message: String) -> std::io::Error {
    std::io::Error::new(std::io::ErrorKind::InvalidInput, message)
}

impl StagedDir {
    /// Starts a run that will replace `target` (created empty if missing).
    /// `owned` tells which files of a finished folder are outputs.
    pub fn create(target: &Path, owned: Owned) -> std::io::Result<StagedDir> {
        // A link would have the swap replace whatever it points at, which
        // may be far from where the user looks.
        if std::fs::symlink_metadata(target).is_ok_and(|m| m.is_symlink()) {
            return Err(invalid(format!(
                "`{}` is a symbolic link; give the directory it points to, or another folder",
                target.display()
            )));
        }
        std::fs::create_dir_all(target)?;
        let target = std::fs::canonicalize(target)?;
        let meta = std::fs::metadata(&target)?;
        if !meta.is_dir() {
            return Err(invalid(format!(
                "`{}` is not a directory",
                target.display()
            )));
        }
        if read_only(&meta) {
            return Err(invalid(format!(
                "`{}` is read-only; make it writable or choose another output directory",
                target.display()
            )));
        }
        if std::env::current_dir().is_ok_and(|cwd| cwd.starts_with(&target)) {
            return Err(invalid(format!(
                "the output directory `{}` holds the current directory; \
                 outputs replace the whole directory, so choose a folder of their own (e.g. `-o build`)",
                target.display()
            )));
        }
        let (parent, name) = match (target.parent(), target.file_name()) {
            (Some(p), Some(n)) => (p.to_path_buf(), n.to_string_lossy().into_owned()),
            _ => return Err(invalid("the output directory cannot be `/`".into())),
        };
        tidy_stale(&parent, &name, &target, owned)?;
        let staging = parent.join(format!(".{name}{STAGE_INFIX}{}", std::process::id()));
        let lock_path = lock_path(&staging);
        let lock = std::fs::File::create(&lock_path)?;
        lock.lock()?;
        if staging.exists() {
            // Our own pid on a folder: left by a dead process before us.
            std::fs::remove_dir_all(&staging)?;
        }
        std::fs::create_dir(&staging)?;
        std::fs::write(staging.join(MARKER), b"")?;
        Ok(StagedDir {
            target,
            staging,
            lock: Some((lock_path, lock)),
            owned,
            written: BTreeSet::new(),
            committed: false,
        })
    }

    /// The real path of the target folder.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// A new output file `rel` (a relative path that stays inside),
    /// created in the staging folder with its parent folders.
    pub fn create_file(&mut self, rel: &str) -> std::io::Result<std::fs::File> {
        std::fs::File::create(self.claim(rel)?)
    }

    /// The output file `rel` as a hard link to `from`, or a copy of it
    /// where no link can be made (another file system); true when linked.
    /// A link shares the bytes: the output is never written through.
    pub fn link_or_copy(&mut self, rel: &str, from: &Path) -> std::io::Result<bool> {
        let to = self.claim(rel)?;
        if std::fs::hard_link(from, &to).is_ok() {
            return Ok(true);
        }
        std::fs::copy(from, &to)?;
        Ok(false)
    }

    /// The staging path of the new output `rel`, its parent folders made.
    fn claim(&mut self, rel: &str) -> std::io::Result<PathBuf> {
        let parts: Option<Vec<&std::ffi::OsStr>> = Path::new(rel)
            .components()
            .map(|c| match c {
                Component::Normal(n) => Some(n),
                _ => None,
            })
            .collect();
        if parts.is_none_or(|p| p.is_empty()) || rel == MARKER {
            return Err(invalid(format!(
                "output path `{rel}` would leave the output directory"
            )));
        }
        if !self.written.insert(rel.to_string()) {
            return Err(invalid(format!("output `{rel}` is written twice")));
        }
        let path = self.staging.join(rel);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent)?;
        }
        Ok(path)
    }

    /// Writes the whole output file `rel`.
    pub fn write(&mut self, rel: &str, bytes: &[u8]) -> std::io::Result<()> {
        let mut f = self.create_file(rel)?;
        f.write_all(bytes)?;
        f.sync_all()
    }

    /// Swaps the new outputs in and removes the previous ones.
    pub fn commit(mut self) -> std::io::Result<Committed> {
        let previous = (self.owned.list)(&self.target);
        for rel in &self.written {
            let old = self.target.join(rel);
            if !previous.contains(rel) && std::fs::symlink_metadata(&old).is_ok() {
                return Err(invalid(format!(
                    "`{}` is not an output of the previous run (its manifest does not list it) \
                     and would be replaced; move it away or choose another output directory",
                    old.display()
                )));
            }
        }
        carry_over(&self.target, &self.staging, &previous)?;
        // The folder keeps its mode (a private build stays private).
        std::fs::set_permissions(
            &self.staging,
            std::fs::metadata(&self.target)?.permissions(),
        )?;
        sync_dir(&self.staging)?;
        std::fs::remove_file(self.staging.join(MARKER))?;
        let retired = swap(&self.staging, &self.target)?;
        self.committed = true;
        if let Some(parent) = self.target.parent() {
            sync_dir(parent)?;
        }
        let kept = retire(&retired, &self.target, &previous, self.owned.record)?;
        Ok(Committed { kept })
    }
}

impl Drop for StagedDir {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.staging);
        }
        if let Some((path, file)) = self.lock.take() {
            let _ = std::fs::remove_file(path);
            drop(file);
        }
    }
}

fn lock_path(staging: &Path) -> PathBuf {
    let mut p = staging.as_os_str().to_owned();
    p.push(".lock");
    PathBuf::from(p)
}

/// Every file, link and folder under `dir`, as paths relative to it,
/// folders before what they hold.
fn walk(dir: &Path) -> std::io::Result<Vec<(String, std::fs::Metadata)>> {
    let mut out = Vec::new();
    let mut stack = vec![PathBuf::new()];
    while let Some(rel) = stack.pop() {
        for entry in std::fs::read_dir(dir.join(&rel))? {
            let entry = entry?;
            let rel = rel.join(entry.file_name());
            let meta = std::fs::symlink_metadata(dir.join(&rel))?;
            if meta.is_dir() {
                stack.push(rel.clone());
            }
            out.push((rel.to_string_lossy().into_owned(), meta));
        }
    }
    Ok(out)
}

/// Links (or, across devices, copies) every file of `target` that is not
/// a previous output into `staging`, so that it survives the swap.
fn carry_over(target: &Path, staging: &Path, previous: &BTreeSet<String>) -> std::io::Result<()> {
    let mut folders = Vec::new();
    for (rel, meta) in walk(target)? {
        let to = staging.join(&rel);
        if meta.is_dir() {
            std::fs::create_dir_all(&to)?;
            let was_empty = std::fs::read_dir(target.join(&rel))?.next().is_none();
            folders.push((to, meta.permissions(), was_empty));
        } else if !previous.contains(&rel) {
            if let Err(e) = std::fs::hard_link(target.join(&rel), &to) {
                if meta.is_symlink() {
                    return Err(e);
                }
                std::fs::copy(target.join(&rel), &to)?;
            }
        }
    }
    // Modes last, deepest first: a folder without write permission must
    // be filled before it gets its mode. A folder that held only previous
    // outputs, none of them written again (`pictures/` after a build with
    // --no-pictures), goes with them; an empty one of the user's stays.
    for (folder, mode, was_empty) in folders.into_iter().rev() {
        if !was_empty && std::fs::read_dir(&folder)?.next().is_none() {
            std::fs::remove_dir(&folder)?;
            continue;
        }
        std::fs::set_permissions(folder, mode)?;
    }
    Ok(())
}

/// A folder nobody may write to: no owner write bit (checked by mode, as
/// root passes every permission check).
#[cfg(unix)]
fn read_only(meta: &std::fs::Metadata) -> bool {
    use std::os::unix::fs::PermissionsExt;
    meta.permissions().mode() & 0o200 == 0
}

#[cfg(not(unix))]
fn read_only(meta: &std::fs::Metadata) -> bool {
    meta.permissions().readonly()
}

/// Puts `staging` where `target` is; returns where the old folder went.
fn swap(staging: &Path, target: &Path) -> std::io::Result<PathBuf> {
    if exchange(staging, target)? {
        return Ok(staging.to_path_buf());
    }
    // No atomic exchange here: for a moment the target is missing, and a
    // kill in that moment leaves the new outputs in the staging folder,
    // which the next run moves in (see `tidy_stale`).
    let mut old = staging.as_os_str().to_owned();
    old.push(".old");
    let old = PathBuf::from(old);
    std::fs::rename(target, &old)?;
    std::fs::rename(staging, target)?;
    Ok(old)
}

#[cfg(target_os = "linux")]
fn exchange(a: &Path, b: &Path) -> std::io::Result<bool> {
    use std::os::unix::ffi::OsStrExt;
    let a = std::ffi::CString::new(a.as_os_str().as_bytes()).map_err(std::io::Error::other)?;
    let b = std::ffi::CString::new(b.as_os_str().as_bytes()).map_err(std::io::Error::other)?;
    // SAFETY: both are NUL-terminated strings that outlive the call.
    let rc = unsafe {
        libc::renameat2(
            libc::AT_FDCWD,
            a.as_ptr(),
            libc::AT_FDCWD,
            b.as_ptr(),
            libc::RENAME_EXCHANGE,
        )
    };
    if rc == 0 {
        return Ok(true);
    }
    let e = std::io::Error::last_os_error();
    match e.raw_os_error() {
        // The file system or the kernel cannot exchange.
        Some(libc::EINVAL | libc::ENOSYS | libc::EOPNOTSUPP) => Ok(false),
        _ => Err(e),
    }
}

#[cfg(not(target_os = "linux"))]
fn exchange(_: &Path, _: &Path) -> std::io::Result<bool> {
    Ok(false)
}

/// Empties the folder that held the previous outputs: its outputs and the
/// links to carried-over files go; a file that appeared in the target
/// during the run moves into the new one. Returns the folder if something
/// had to stay in it.
fn retire(
    old: &Path,
    target: &Path,
    previous: &BTreeSet<String>,
    record: Option<&str>,
) -> std::io::Result<Option<PathBuf>> {
    let entries = walk(old)?;
    let is_record = |rel: &String| Some(rel.as_str()) == record;
    let files = entries
        .iter()
        .filter(|(rel, m)| !m.is_dir() && !is_record(rel));
    let last = entries.iter().filter(|(rel, _)| is_record(rel));
    for (rel, meta) in files.chain(last) {
        let here = old.join(rel);
        let there = target.join(rel);
        if previous.contains(rel) || rel == MARKER || same_file(meta, &there) {
            std::fs::remove_file(&here)?;
        } else if std::fs::symlink_metadata(&there).is_err() {
            if let Some(parent) = there.parent() {
                std::fs::create_dir_all(parent)?;
            }
            std::fs::rename(&here, &there)?;
        }
    }
    // Deepest first, so that a folder is empty when its turn comes.
    for (rel, meta) in entries.iter().rev() {
        if meta.is_dir() {
            let _ = std::fs::remove_dir(old.join(rel));
        }
    }
    match std::fs::remove_dir(old) {
        Ok(()) => Ok(None),
        Err(_) => Ok(Some(old.to_path_buf())),
    }
}

#[cfg(unix)]
fn same_file(meta: &std::fs::Metadata, other: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    std::fs::symlink_metadata(other).is_ok_and(|m| m.dev() == meta.dev() && m.ino() == meta.ino())
}

#[cfg(not(unix))]
fn same_file(meta: &std::fs::Metadata, other: &Path) -> bool {
    // Without inode numbers, a carried-over copy matches by size and time.
    std::fs::symlink_metadata(other)
        .is_ok_and(|m| m.len() == meta.len() && m.modified().ok() == meta.modified().ok())
}

/// Staging folders of runs into `target` that died (their lock is free):
/// an incomplete one is deleted; a complete one (no marker: killed during
/// the swap) is retired like a previous output folder, or moved in if the
/// target went missing.
fn tidy_stale(parent: &Path, name: &str, target: &Path, owned: Owned) -> std::io::Result<()> {
    let prefix = format!(".{name}{STAGE_INFIX}");
    let mut stale: Vec<(String, PathBuf)> = Vec::new();
    let mut locks: Vec<PathBuf> = Vec::new();
    for entry in std::fs::read_dir(parent)? {
        let entry = entry?;
        let file_name = entry.file_name().to_string_lossy().into_owned();
        match file_name.strip_prefix(&prefix) {
            Some(rest) if rest.ends_with(".lock") => locks.push(entry.path()),
            Some(rest) => stale.push((rest.to_string(), entry.path())),
            None => {}
        }
    }
    // A new folder that never got swapped in goes first, so that the old
    // one beside it retires into it and not into an empty target.
    stale.sort_by_key(|(rest, _)| rest.ends_with(".old"));
    for (rest, dir) in stale {
        let pid = rest.strip_suffix(".old").unwrap_or(&rest);
        let lock = parent.join(format!("{prefix}{pid}.lock"));
        // The lock is made before the folder and removed after it, so a
        // folder without one is abandoned too.
        if !lock_is_free(&lock)? {
            continue;
        }
        if dir.join(MARKER).exists() {
            std::fs::remove_dir_all(&dir)?;
        } else if target_is_empty(target)? && !rest.ends_with(".old") {
            std::fs::remove_dir(target)?;
            std::fs::rename(&dir, target)?;
        } else {
            retire(&dir, target, &(owned.list)(&dir), owned.record)?;
        }
    }
    for lock in locks {
        let dir = PathBuf::from(lock.to_string_lossy().trim_end_matches(".lock"));
        let old = dir.with_file_name(format!(
            "{}.old",
            dir.file_name().unwrap_or_default().to_string_lossy()
        ));
        if !dir.exists() && !old.exists() && lock_is_free(&lock)? {
            let _ = std::fs::remove_file(&lock);
        }
    }
    Ok(())
}

/// Whether no live run holds the lock file `lock` (or there is none).
fn lock_is_free(lock: &Path) -> std::io::Result<bool> {
    let Ok(f) = std::fs::File::open(lock) else {
        return Ok(true);
    };
    match f.try_lock() {
        Ok(()) => Ok(true),
        Err(std::fs::TryLockError::WouldBlock) => Ok(false),
        Err(std::fs::TryLockError::Error(e)) => Err(e),
    }
}

fn target_is_empty(target: &Path) -> std::io::Result<bool> {
    Ok(std::fs::read_dir(target)?.next().is_none())
}

fn sync_dir(dir: &Path) -> std::io::Result<()> {
    // Folders cannot be opened for syncing everywhere; durability of the
    // rename is then the file system's.
    match std::fs::File::open(dir) {
        Ok(f) => f.sync_all().or(Ok(())),
        Err(_) => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn listed(dir: &Path) -> BTreeSet<String> {
        std::fs::read_to_string(dir.join("list"))
            .map(|t| {
                t.lines()
                    .map(str::to_string)
                    .chain(["list".into()])
                    .collect()
            })
            .unwrap_or_default()
    }

    const LISTED: Owned = Owned {
        list: listed,
        record: Some("list"),
    };

    fn run(target: &Path, files: &[(&str, &str)]) -> Committed {
        let mut d = StagedDir::create(target, LISTED).unwrap();
        let names: Vec<&str> = files.iter().map(|(n, _)| *n).collect();
        for (name, text) in files {
            d.write(name, text.as_bytes()).unwrap();
        }
        d.write("list", names.join("\n").as_bytes()).unwrap();
        d.commit().unwrap()
    }

    fn tree(dir: &Path) -> Vec<(String, String)> {
        let mut v: Vec<(String, String)> = walk(dir)
            .unwrap()
            .into_iter()
            .filter(|(_, m)| !m.is_dir())
            .map(|(rel, _)| {
                let text = std::fs::read_to_string(dir.join(&rel)).unwrap();
                (rel, text)
            })
            .collect();
        v.sort();
        v
    }

    #[cfg(unix)]
    #[test]
    fn folder_modes_survive_a_run() {
        use std::os::unix::fs::PermissionsExt;
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("out");
        run(&out, &[("a", "1")]);
        std::fs::create_dir(out.join("private")).unwrap();
        std::fs::write(out.join("private/key"), "mine").unwrap();
        std::fs::set_permissions(out.join("private"), std::fs::Permissions::from_mode(0o700))
            .unwrap();
        std::fs::set_permissions(&out, std::fs::Permissions::from_mode(0o750)).unwrap();
        run(&out, &[("a", "2")]);
        assert_eq!((mode(&out), mode(&out.join("private"))), (0o750, 0o700));
        assert_eq!(
            std::fs::read_to_string(out.join("private/key")).unwrap(),
            "mine"
        );
    }

    #[cfg(unix)]
    #[test]
    fn a_linked_or_read_only_target_is_refused_before_anything_moves() {
        use std::os::unix::fs::PermissionsExt;
        let tmp = tempfile::tempdir().unwrap();
        let victim = tmp.path().join("victim");
        std::fs::create_dir(&victim).unwrap();
        std::fs::write(victim.join("precious"), "x").unwrap();
        let link = tmp.path().join("build");
        std::os::unix::fs::symlink(&victim, &link).unwrap();
        let err = StagedDir::create(&link, LISTED)
            .err()
            .expect("a link is refused");
        assert!(err.to_string().contains("symbolic link"), "{err}");
        let ro = tmp.path().join("ro");
        run(&ro, &[("a", "1")]);
        std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o555)).unwrap();
        let err = StagedDir::create(&ro, LISTED)
            .err()
            .expect("read-only is refused");
        assert!(err.to_string().contains("read-only"), "{err}");
        std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o755)).unwrap();
        assert_eq!(
            tree(&ro),
            [("a".into(), "1".into()), ("list".into(), "a".into())]
        );
        assert_eq!(tree(&victim), [("precious".into(), "x".into())]);
        // Nothing was staged beside them.
        assert_eq!(std::fs::read_dir(tmp.path()).unwrap().count(), 3);
    }

    #[test]
    fn a_run_replaces_the_previous_outputs_and_keeps_the_users_files() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("out");
        assert!(run(&out, &[("a", "1"), ("sub/b", "1")]).kept.is_none());
        std::fs::write(out.join("notes.txt"), "mine").unwrap();
        std::fs::create_dir(out.join("images")).unwrap();
        std::fs::write(out.join("images/0.png"), "rendered").unwrap();
        run(&out, &[("a", "2"), ("c", "2")]);
        assert_eq!(
            tree(&out),
            [
                ("a".into(), "2".into()),
                ("c".into(), "2".into()),
                ("images/0.png".into(), "rendered".into()),
                ("list".into(), "a\nc".into()),
                ("notes.txt".into(), "mine".into()),
            ]
        );
        // Nothing is left beside the target.
        assert_eq!(std::fs::read_dir(tmp.path()).unwrap().count(), 1);
        // `sub/`, which held only an output not written again, went with
        // it; an empty folder of the user's stays.
        assert!(!out.join("sub").exists());
        std::fs::create_dir(out.join("empty")).unwrap();
        run(&out, &[("a", "3")]);
        assert!(out.join("empty").is_dir());
    }

    #[test]
    fn a_file_that_is_no_output_is_never_overwritten() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("out");
        std::fs::create_dir(&out).unwrap();
        std::fs::write(out.join("a"), "mine").unwrap();
        let mut d = StagedDir::create(&out, LISTED).unwrap();
        d.write("a", b"new").unwrap();
        let e = d.commit().unwrap_err();
        assert!(e.to_string().contains("not an output"), "{e}");
        assert_eq!(std::fs::read_to_string(out.join("a")).unwrap(), "mine");
        assert_eq!(std::fs::read_dir(tmp.path()).unwrap().count(), 1);
    }

    #[test]
    fn output_paths_stay_inside() {
        let tmp = tempfile::tempdir().unwrap();
        let mut d = StagedDir::create(&tmp.path().join("out"), LISTED).unwrap();
        for bad in ["../x", "/etc/x", "a/../../x", "", ".", MARKER] {
            assert!(d.create_file(bad).is_err(), "{bad}");
        }
        assert!(d.create_file("meshes/part.stl").is_ok());
        assert!(d.create_file("meshes/part.stl").is_err(), "twice");
    }

    #[test]
    fn a_dead_runs_staging_folder_is_tidied() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("out");
        run(&out, &[("a", "1")]);
        // An incomplete one: deleted. (No lock file: its run died before
        // making one, or a tidy run removed it.)
        let dead = tmp.path().join(format!(".out{STAGE_INFIX}999999999"));
        std::fs::create_dir(&dead).unwrap();
        std::fs::write(dead.join(MARKER), "").unwrap();
        std::fs::write(dead.join("a"), "half").unwrap();
        run(&out, &[("a", "2")]);
        assert_eq!(std::fs::read_to_string(out.join("a")).unwrap(), "2");
        assert_eq!(std::fs::read_dir(tmp.path()).unwrap().count(), 1);
        // A retired previous folder with a file written into it during the
        // run: the outputs go, the file moves in.
        std::fs::create_dir(&dead).unwrap();
        std::fs::write(dead.join("a"), "1").unwrap();
        std::fs::write(dead.join("list"), "a").unwrap();
        std::fs::write(dead.join("late.txt"), "late").unwrap();
        run(&out, &[("a", "3")]);
        assert_eq!(
            std::fs::read_to_string(out.join("late.txt")).unwrap(),
            "late"
        );
        assert_eq!(std::fs::read_to_string(out.join("a")).unwrap(), "3");
        assert_eq!(std::fs::read_dir(tmp.path()).unwrap().count(), 1);
    }

    #[test]
    fn an_abandoned_run_leaves_the_target_as_it_was() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("out");
        run(&out, &[("a", "1")]);
        let mut d = StagedDir::create(&out, LISTED).unwrap();
        d.write("a", b"2").unwrap();
        drop(d);
        assert_eq!(
            tree(&out),
            [("a".into(), "1".into()), ("list".into(), "a".into())]
        );
        assert_eq!(std::fs::read_dir(tmp.path()).unwrap().count(), 1);
    }
}
