//! The `vservo` executable: every role (launcher, stages, tools) in one binary.

fn main() {
    std::process::exit(vservo_supervisor::cli::main());
}
