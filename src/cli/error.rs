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
        let code = if error.downcast_ref::<ScenarioError>().is_some()
            || error.downcast_ref::<BadInput>().is_some()
            || error
                .downcast_ref::<vservo_supervisor::launch::InstanceInUse>()
                .is_some()
            || error
                .downcast_ref::<vservo_supervisor::record::NotMcap>()
                .is_some()
            || error
                .downcast_ref::<vservo_ipc::access::UntrustedPath>()
                .is_some()
            || error
                .downcast_ref::<vservo_supervisor::replay::NotReplayable>()
                .is_some()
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
