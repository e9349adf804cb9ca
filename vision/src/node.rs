//! The vision process: the iceoryx2 shell around [`crate::Vision`].
