//! The plant process: the iceoryx2 shell around [`crate::Plant`].
