//! The `vservo` executable: a thin shell around [`vservo::run`].

// The test build counts each stage loop's allocations (`--alloc-report`).
#[cfg(feature = "test-stages")]
#[global_allocator]
static ALLOC: vservo_runtime::allocs::Counting = vservo_runtime::allocs::Counting;

fn main() -> std::process::ExitCode {
    vservo::run(std::env::args_os())
}
