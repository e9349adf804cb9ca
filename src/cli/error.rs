//! Errors with the exit code they map to: bad input (2) is a
//! [`vservo_model::ScenarioError`] or a [`BadInput`]; anything else is 1.

use vservo_model::ScenarioError;

use vservo_runtime::exit::{EXIT_BAD_INPUT, EXIT_FAILURE};

/// An error with the exit code it maps to.
#[derive(Debug)]
pub struct Failure {
    /// Process exit code.
    pub code: i32,
    /// What went wrong.
    pub error: anyhow::Error,
}

impl<E: Into<anyhow::Error>> From<E> for Failure {
    fn from(e: E) -> Self {
        let error = e.into();
        let code = if error.is::<ScenarioError>()
            || error.is::<BadInput>()
            || error.is::<vservo_supervisor::launch::InstanceInUse>()
            || error.is::<vservo_supervisor::record::NotMcap>()
            || error.is::<vservo_ipc::access::UntrustedPath>()
            || error.is::<vservo_supervisor::replay::NotReplayable>()
        {
            EXIT_BAD_INPUT
        } else {
            EXIT_FAILURE
        };
        Failure { code, error }
    }
}

/// A bad argument value (exit code 2).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct BadInput(pub String);
