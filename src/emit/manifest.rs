//! `manifest.json`: what a build read and wrote, with SHA-256 content
//! hashes, so a cluster or a cache can tell whether anything changed.

use serde::Serialize;
use sha2::{Digest, Sha256};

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

#[derive(Serialize)]
struct Manifest<'a> {
    format: &'static str,
    assembly: &'a str,
    asmc_version: &'static str,
    /// `I/N` when only one shard of the render jobs was written.
    #[serde(skip_serializing_if = "Option::is_none")]
    shard: Option<String>,
    inputs: &'a [Entry],
    outputs: &'a [Entry],
}

pub fn emit(
    assembly: &str,
    shard: Option<String>,
    inputs: &mut Vec<Entry>,
    outputs: &mut Vec<Entry>,
) -> String {
    inputs.sort_by(|a, b| a.path.cmp(&b.path));
    outputs.sort_by(|a, b| a.path.cmp(&b.path));
    let m = Manifest {
        format: FORMAT,
        assembly,
        asmc_version: env!("CARGO_PKG_VERSION"),
        shard,
        inputs,
        outputs,
    };
    let mut out = serde_json::to_string_pretty(&m).expect("manifest serialises");
    out.push('\n');
    out
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}
