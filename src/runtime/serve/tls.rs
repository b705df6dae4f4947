//! HTTPS: the certificate `asmc serve` presents, given as PEM files or made
//! on first start and kept for the next ones.
//!
//! A browser grants the camera only to a secure context: `http://127.0.0.1`
//! is one, `http://192.168.1.20:8765` from a phone is not. A self-signed
//! certificate makes the page a secure context once the user accepts it;
//! keeping it across starts means accepting it once, and its fingerprint
//! (printed at start) lets the user check that it is this server's.

use rustls::pki_types::pem::PemObject;
use rustls::pki_types::{CertificateDer, PrivateKeyDer};
use sha2::{Digest, Sha256};
use std::net::{IpAddr, SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Where the certificate comes from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TlsSource {
    /// A certificate chain and its private key, as PEM files.
    Files { cert: PathBuf, key: PathBuf },
    /// The self-signed certificate kept in this folder, made there first
    /// when it holds none.
    SelfSigned { dir: PathBuf },
}

/// A loaded certificate, ready to serve.
#[derive(Clone)]
pub struct Tls {
    /// The rustls settings: the certificate, HTTP/1.1 only (browsers open
    /// WebSockets over HTTP/1.1).
    pub config: Arc<rustls::ServerConfig>,
    /// SHA-256 of the leaf certificate, as `AB:CD:…`.
    pub fingerprint: String,
    /// Set when the certificate was made on this start: where it lies.
    pub created: Option<PathBuf>,
}

impl std::fmt::Debug for Tls {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Tls")
            .field("fingerprint", &self.fingerprint)
            .field("created", &self.created)
            .finish()
    }
}

/// Why no certificate could be loaded or made.
#[derive(Debug, thiserror::Error)]
pub enum TlsError {
    /// A PEM file could not be read or holds no certificate or key.
    #[error("cannot read the TLS {what} `{path}`: {reason}")]
    Read {
        what: &'static str,
        path: PathBuf,
        reason: String,
    },
    /// The certificate and key do not make a usable server identity.
    #[error("the TLS certificate and key cannot be used: {0}")]
    Invalid(String),
    /// The self-signed certificate could not be made or kept.
    #[error("cannot make the self-signed certificate in `{dir}`: {reason}")]
    Create { dir: PathBuf, reason: String },
}

const CERT_FILE: &str = "cert.pem";
const KEY_FILE: &str = "key.pem";

/// The folder a self-signed certificate is kept in: `asmc/tls` in the
/// user's configuration folder (`$XDG_CONFIG_HOME`, else `~/.config`).
pub fn default_dir() -> Option<PathBuf> {
    let base = std::env::var_os("XDG_CONFIG_HOME")
        .filter(|v| !v.is_empty())
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".config")))?;
    Some(base.join("asmc").join("tls"))
}

/// The address other devices on the network reach this machine at: that
/// of the interface a packet to the outside would leave by. Connecting a
/// UDP socket sends nothing; without a route there is no such address.
pub fn lan_address() -> Option<IpAddr> {
    let socket = UdpSocket::bind("0.0.0.0:0").ok()?;
    socket.connect("192.0.2.1:9").ok()?;
    let ip = socket.local_addr().ok()?.ip();
    (!ip.is_unspecified() && !ip.is_loopback()).then_some(ip)
}

/// The address a client uses for a server listening on `listen`: the LAN
/// address when it listens on every interface.
pub fn reachable_address(listen: SocketAddr) -> SocketAddr {
    if listen.ip().is_unspecified() {
        if let Some(ip) = lan_address() {
            return SocketAddr::new(ip, listen.port());
        }
    }
    listen
}

/// Loads the certificate of `source`; a self-signed one is made for
/// `localhost`, the loopback addresses and `names` when its folder holds
/// none yet.
pub fn load(source: &TlsSource, names: &[String]) -> Result<Tls, TlsError> {
    let (cert_path, key_path, created) = match source {
        TlsSource::Files { cert, key } => (cert.clone(), key.clone(), None),
        TlsSource::SelfSigned { dir } => {
            let (cert, key) = (dir.join(CERT_FILE), dir.join(KEY_FILE));
            if cert.exists() && key.exists() {
                (cert, key, None)
            } else {
                create_self_signed(dir, names)?;
                (cert, key, Some(dir.clone()))
            }
        }
    };
    let read = |what: &'static str, path: &Path, reason: String| TlsError::Read {
        what,
        path: path.to_path_buf(),
        reason,
    };
    let certs: Vec<CertificateDer<'static>> = CertificateDer::pem_file_iter(&cert_path)
        .map_err(|e| read("certificate", &cert_path, e.to_string()))?
        .collect::<Result<_, _>>()
        .map_err(|e| read("certificate", &cert_path, e.to_string()))?;
    let Some(leaf) = certs.first() else {
        return Err(read(
            "certificate",
            &cert_path,
            "it holds no PEM certificate".into(),
        ));
    };
    let fingerprint = fingerprint(leaf);
    let key = PrivateKeyDer::from_pem_file(&key_path)
        .map_err(|e| read("private key", &key_path, e.to_string()))?;
    // rustls 0.23.48 deprecated ring's provider to steer users to
    // aws-lc-rs for post-quantum key exchange; aws-lc-rs is a long C and
    // cmake build on CI's two cores, and a self-signed LAN certificate
    // gains nothing from it.
    #[allow(deprecated)]
    let provider = rustls::crypto::ring::default_provider();
    let mut config = rustls::ServerConfig::builder_with_provider(Arc::new(provider))
        .with_safe_default_protocol_versions()
        .map_err(|e| TlsError::Invalid(e.to_string()))?
        .with_no_client_auth()
        .with_single_cert(certs, key)
        .map_err(|e| TlsError::Invalid(e.to_string()))?;
    config.alpn_protocols = vec![b"http/1.1".to_vec()];
    Ok(Tls {
        config: Arc::new(config),
        fingerprint,
        created,
    })
}

fn fingerprint(cert: &CertificateDer<'_>) -> String {
    Sha256::digest(cert.as_ref())
        .iter()
        .map(|b| format!("{b:02X}"))
        .collect::<Vec<_>>()
        .join(":")
}

fn create_self_signed(dir: &Path, names: &[String]) -> Result<(), TlsError> {
    let failed = |reason: String| TlsError::Create {
        dir: dir.to_path_buf(),
        reason,
    };
    let mut sans = vec![
        "localhost".to_string(),
        "127.0.0.1".to_string(),
        "::1".to_string(),
    ];
    for n in names {
        if !sans.contains(n) {
            sans.push(n.clone());
        }
    }
    let made = rcgen::generate_simple_self_signed(sans).map_err(|e| failed(e.to_string()))?;
    std::fs::create_dir_all(dir).map_err(|e| failed(e.to_string()))?;
    // The key first and readable by the user alone; the certificate last,
    // since a folder with both is taken as complete.
    write_private(
        &dir.join(KEY_FILE),
        made.signing_key.serialize_pem().as_bytes(),
    )
    .map_err(|e| failed(e.to_string()))?;
    std::fs::write(dir.join(CERT_FILE), made.cert.pem()).map_err(|e| failed(e.to_string()))
}

fn write_private(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    let mut options = std::fs::OpenOptions::new();
    options.write(true).create(true).truncate(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.mode(0o600);
    }
    let mut file = options.open(path)?;
    file.write_all(bytes)?;
    file.sync_all()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_self_signed_certificate_is_made_once_and_kept() {
        let dir = tempfile::tempdir().expect("tempdir");
        let source = TlsSource::SelfSigned {
            dir: dir.path().join("tls"),
        };
        let first = load(&source, &["192.168.1.20".into()]).expect("made");
        assert!(first.created.is_some());
        assert_eq!(first.fingerprint.len(), 32 * 3 - 1);
        let again = load(&source, &[]).expect("kept");
        assert_eq!(again.created, None);
        assert_eq!(again.fingerprint, first.fingerprint);
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(dir.path().join("tls").join(KEY_FILE))
                .expect("key")
                .permissions()
                .mode();
            assert_eq!(mode & 0o077, 0, "the key is the user's alone");
        }
        let files = TlsSource::Files {
            cert: dir.path().join("tls").join(CERT_FILE),
            key: dir.path().join("tls").join(KEY_FILE),
        };
        assert_eq!(
            load(&files, &[]).expect("files").fingerprint,
            first.fingerprint
        );
    }

    #[test]
    fn unreadable_or_empty_pem_files_are_explained() {
        let dir = tempfile::tempdir().expect("tempdir");
        let empty = dir.path().join("empty.pem");
        std::fs::write(&empty, "no pem here\n").expect("write");
        let err = load(
            &TlsSource::Files {
                cert: empty.clone(),
                key: empty.clone(),
            },
            &[],
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("no PEM certificate"), "{err}");
        let err = load(
            &TlsSource::Files {
                cert: dir.path().join("missing.pem"),
                key: empty,
            },
            &[],
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("missing.pem"), "{err}");
    }
}
