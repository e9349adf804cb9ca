//! The vservo safety core, plain code with no I/O: the stability certificate
//! of Theorems 1 and 2 ([`certificate`]), which guarantee each law has
//! ([`guarantee`]), the online monitor that holds a run against it
//! ([`monitor`]), and the supervisor's per-step liveness verdicts
//! ([`liveness`]); a serial arm's extremes in [`serial_certificate`]. The supervisor process and `vservo sim` call the same code.

#![forbid(unsafe_code)]

pub mod certificate;
pub mod guarantee;
pub mod liveness;
pub mod monitor;
pub mod noise;
pub mod serial_certificate;

pub use certificate::{Certificate, CertificateReport};

/// The certificate of any scenario along its nominal trajectory: the
/// two-link arm's ([`certificate::certify`]) or a serial arm's
/// ([`serial_certificate::certify`]).
pub fn certify(sc: &vservo_model::Scenario) -> Certificate {
    if sc.is_serial() {
        serial_certificate::certify(sc)
    } else {
        certificate::certify(sc)
    }
}
pub use guarantee::Guarantee;
pub use monitor::{Monitor, MonitorReport, PsiReport, Reason, State, Verdict};
