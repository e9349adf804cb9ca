//! How a process's Zenoh session is reached and who may use it: plain
//! data, shared by the session's configuration, its access control and
//! the command line.

/// The PEM files of a process's TLS links: the CA that signs every
/// certificate of the run, and this process's own certificate and key.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TlsFiles {
    /// The CA certificate (`--zenoh-tls-ca`).
    pub ca: std::path::PathBuf,
    /// This process's certificate (`--zenoh-tls-cert`).
    pub cert: std::path::PathBuf,
    /// Its private key (`--zenoh-tls-key`).
    pub key: std::path::PathBuf,
}

/// How this process's Zenoh session is reached and who may use it.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ZenohLinks {
    /// Endpoints to listen on (`quic/127.0.0.1:7447`).
    pub listen: Vec<String>,
    /// Endpoints to connect to.
    pub connect: Vec<String>,
    /// A router (the supervisor: it forwards between the stages) or a
    /// client (a stage).
    pub router: bool,
    /// Mutual TLS with these files; plain links without.
    pub tls: Option<TlsFiles>,
    /// The router's run instance: with TLS, its access control is the
    /// run's ([`crate::zenoh_acl`]).
    pub instance: Option<String>,
}
