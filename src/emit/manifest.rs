//! `manifest.json`: what a build read and wrote, with SHA-256 content
//! hashes, so a cluster or a cache can tell whether anything changed, and
//! the id of the build that wrote the directory.

use serde::Serialize;
use sha2::{Digest, Sha256};
use std::collections::BTreeSet;
use std::path::Path;

/// The manifest's own name in the build directory.
pub const NAME: &str = "manifest.json";

pub const FORMAT: &str = "asmc-manifest/1";

#[derive(Serialize)]
pub struct Entry {
    pub path: String,
    pub bytes: u64,
    pub sha256: String,
}

impl Entry {
    pub fn of(path: String, content: &[u8]) -> Entry {
        Entry {
            path,
            bytes: content.len() as u64,
            sha256: hex(&Sha256::digest(content)),
        }
    }
}

/// A writer that hashes and counts what passes through it.
pub struct Hashing<W> {
    pub inner: W,
    hasher: Sha256,
    bytes: u64,
}

impl<W: std::io::Write> Hashing<W> {
    pub fn new(inner: W) -> Self {
        Hashing {
            inner,
            hasher: Sha256::new(),
            bytes: 0,
        }
    }

    pub fn entry(&self, path: String) -> Entry {
        Entry {
            path,
            bytes: self.bytes,
            sha256: hex(&self.hasher.clone().finalize()),
        }
    }
}

impl<W: std::io::Write> std::io::Write for Hashing<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.hasher.update(&buf[..n]);
        self.bytes += n as u64;
        Ok(n)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

/// The options of `asmc build` that change what it writes.
#[derive(Serialize)]
pub struct Options {
    /// Render jobs per state.
    pub samples: u64,
    /// `I/N` when only one shard of the render jobs was written.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub shard: Option<String>,
    /// `false` when the build drew no state pictures (`--no-pictures`);
    /// left out when it did, so that ids of builds before pictures hold.
    #[serde(skip_serializing_if = "is_true")]
    pub pictures: bool,
    /// `--sequences` and `--hold`, when the build wrote sequences.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sequences: Option<super::sequences::SequenceOptions>,
}

fn is_true(b: &bool) -> bool {
    *b
}

#[derive(Serialize)]
struct Manifest<'a> {
    format: &'static str,
    /// SHA-256 of the version, the options and the inputs: equal ids, equal
    /// outputs. A reader checks that the directory it reads is the build it
    /// expects, and each output's hash.
    build_id: String,
    assembly: &'a str,
    asmc_version: &'static str,
    /// Kept beside `options` for readers of the first manifests.
    #[serde(skip_serializing_if = "Option::is_none")]
    shard: &'a Option<String>,
    options: &'a Options,
    inputs: &'a [Entry],
    outputs: &'a [Entry],
}

pub fn emit(
    assembly: &str,
    options: &Options,
    inputs: &mut Vec<Entry>,
    outputs: &mut Vec<Entry>,
) -> String {
    inputs.sort_by(|a, b| a.path.cmp(&b.path));
    outputs.sort_by(|a, b| a.path.cmp(&b.path));
    let m = Manifest {
        format: FORMAT,
        build_id: build_id(assembly, options, inputs),
        assembly,
        asmc_version: env!("CARGO_PKG_VERSION"),
        shard: &options.shard,
        options,
        inputs,
        outputs,
    };
    let mut out = serde_json::to_string_pretty(&m).expect("manifest serialises");
    out.push('\n');
    out
}

/// SHA-256 of what decides the states, their classes and the images: the
/// version, the assembly, the images per state and the inputs (in path
/// order). Known before any output is written, so that outputs can carry
/// it (docs/formats.md#provenance). Not the shard: a shard build holds a
/// part of the same images, and the shards of a cluster job fill one
/// dataset. Not `--no-pictures`: the pictures are not in the dataset.
pub fn build_id(assembly: &str, options: &Options, inputs: &[Entry]) -> String {
    let mut inputs: Vec<&Entry> = inputs.iter().collect();
    inputs.sort_by(|a, b| a.path.cmp(&b.path));
    let identity = serde_json::json!({
        "asmc_version": env!("CARGO_PKG_VERSION"),
        "assembly": assembly,
        "options": { "samples": options.samples },
        "inputs": inputs,
    });
    hex(&Sha256::digest(identity.to_string().as_bytes()))
}

/// A manifest lists a few hundred files; this is far beyond any.
const MAX_MANIFEST_BYTES: u64 = 64 << 20;

/// The files a build wrote, read from its manifest.
pub const OWNED: crate::atomic::Owned = crate::atomic::Owned {
    list: owned,
    record: Some(NAME),
};

/// The files of the build in `dir` (its manifest and the outputs it
/// lists); empty without a readable manifest.
fn owned(dir: &Path) -> BTreeSet<String> {
    // A manifest that is a link (to `/dev/zero`, say) or a FIFO is not one
    // a build wrote.
    let path = dir.join(NAME);
    if std::fs::symlink_metadata(&path).map_or(true, |m| !m.is_file()) {
        return BTreeSet::new();
    }
    let Ok(text) = crate::input::read_text_capped(&path, MAX_MANIFEST_BYTES) else {
        return BTreeSet::new();
    };
    let Ok(doc) = serde_json::from_str::<serde_json::Value>(&text) else {
        return BTreeSet::new();
    };
    let listed = doc["outputs"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|o| o["path"].as_str())
        .map(str::to_string);
    listed.chain([NAME.to_string()]).collect()
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}
