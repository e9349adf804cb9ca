//! The exit codes of `vservo`, a contract scripts depend on.

/// The run completed.
pub const EXIT_OK: i32 = 0;
/// Anything else went wrong.
pub const EXIT_FAILURE: i32 = 1;
/// Bad input (scenario file, arguments): nothing was computed.
pub const EXIT_BAD_INPUT: i32 = 2;
/// The run ended in a safe hold (fault).
pub const EXIT_SAFE_HOLD: i32 = 3;
