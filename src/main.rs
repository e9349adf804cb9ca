//! The `vservo` executable: a thin shell around [`vservo::run`].

fn main() -> std::process::ExitCode {
    vservo::run(std::env::args_os())
}
