//! The vservo safety core, plain code with no I/O: the stability certificate
//! of Theorems 1 and 2 ([`certificate`]), which guarantee each law has
//! ([`guarantee`]), the online monitor that holds a run against it
//! ([`monitor`]), and the supervisor's per-step liveness verdicts
//! ([`liveness`]). The certificate is written once for n joints, the arm
//! seen through [`vservo_model::nominal::NominalView`]. The supervisor
//! process and `vservo sim` call the same code.

#![forbid(unsafe_code)]

pub mod certificate;
pub mod guarantee;
pub mod liveness;
pub mod monitor;
pub mod noise;
mod watch;

pub use certificate::{Certificate, CertificateReport};

pub use certificate::certify;
pub use guarantee::Guarantee;
pub use monitor::{Monitor, MonitorReport, PsiReport, Reason, State, Verdict};
