//! The controller process: the iceoryx2 shell around [`crate::Controller`].
