//! The end-to-end tests: one binary that starts the real `vservo`
//! executable (through `CARGO_BIN_EXE_vservo`) and its real processes over
//! real iceoryx2 shared memory. Every wait on a child is bounded, every run
//! has its own instance, and nothing asserts a wall-clock count.

mod bench_smoke;
mod camera_size;
mod cli;
mod external;
mod faults;
mod four_process;
mod fuzz_flags;
mod launch_script;
mod model;
mod monitor;
mod mujoco;
mod paper_sweep;
mod recording;
mod security;
mod serial;
mod support;
mod urdf;
#[cfg(feature = "zenoh")]
mod zenoh;
