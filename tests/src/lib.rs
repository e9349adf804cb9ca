//! Helpers for the end-to-end tests that start the real `vservo` processes.

use std::path::PathBuf;
use std::process::Command;

/// The `vservo` executable of this build (next to the test binary's
/// `deps/` folder), or `$VSERVO_BIN`.
pub fn vservo_bin() -> PathBuf {
    if let Some(p) = std::env::var_os("VSERVO_BIN") {
        return PathBuf::from(p);
    }
    let exe = std::env::current_exe().expect("test executable path");
    let dir = exe
        .parent()
        .and_then(|d| d.parent())
        .expect("target/<profile>/deps");
    let bin = dir.join("vservo");
    assert!(
        bin.exists(),
        "{} not built: run the tests with `cargo test --workspace` (it builds the binary) or set VSERVO_BIN",
        bin.display()
    );
    bin
}

/// A `vservo` command.
pub fn vservo() -> Command {
    Command::new(vservo_bin())
}

/// A fresh scratch folder for one test.
pub fn scratch(test: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vservo-e2e-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch dir");
    d
}

/// A service-name instance unique to this test process and test.
pub fn instance(test: &str) -> String {
    format!("t{}{}", std::process::id(), test)
}

/// Reads a JSON report.
pub fn report(path: &std::path::Path) -> serde_json::Value {
    let text =
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    serde_json::from_str(&text).expect("valid JSON report")
}

/// Whether a process with this pid still exists (and is not a zombie).
pub fn alive(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(s) => !s
            .rsplit(')')
            .next()
            .is_some_and(|rest| rest.trim_start().starts_with('Z')),
        Err(_) => false,
    }
}
