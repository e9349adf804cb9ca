//! The stage roles `vservo plant|vision|controller`, as the launcher starts
//! them: pinning, timer slack and scheduling first, then the stage's shell.

use std::time::Duration;

use anyhow::Result;
use vservo_model::Scenario;
use vservo_runtime::stage;
use vservo_shm_types::ServiceNames;
use vservo_supervisor::launch;

use super::args::{StageArgs, parse_law, parse_mode};
use super::error::Failure;
use vservo_runtime::exit::EXIT_OK;

/// The transport of a stage's ports, and over Zenoh its session's links.
struct Ports {
    transport: vservo_ipc::Transport,
    zenoh: Option<vservo_ipc::ZenohLinks>,
}

impl Ports {
    /// The stage's node, named `name`.
    fn node(&self, name: &str) -> Result<vservo_ipc::IpcNode> {
        match &self.zenoh {
            Some(links) => vservo_ipc::zenoh_node(name, links),
            None => vservo_ipc::node(name, self.transport),
        }
    }
}

/// Pins, schedules and configures the stage; its scenario and what its
/// ports are opened on.
fn start(a: &StageArgs) -> Result<(Scenario, Ports)> {
    super::args::check_instance(&a.instance)?;
    if let Some(c) = a.cpu
        && !vservo_ipc::pin_to_cpu(c)
    {
        tracing::warn!(cpu = c, "could not pin to the CPU");
    }
    if a.mode == "realtime" {
        // Vision and the controller sleep to shortly before their input is
        // due; with the default 50 µs slack they would wake after it.
        vservo_ipc::set_timer_slack(a.timer_slack_ns);
    }
    if a.rt_priority > 0 && a.mode == "realtime" {
        launch::take_fifo(a.rt_priority);
        // A real-time stage does not wait on page faults once it runs.
        if let Err(e) = vservo_ipc::lock_memory() {
            tracing::warn!(error = %e, "memory not locked (mlockall)");
        }
    }
    let transport = super::args::parse_transport(&a.transport)?;
    let tls = super::args::check_zenoh_endpoints(
        transport,
        &a.zenoh_connect,
        &a.zenoh_listen,
        &a.zenoh_security,
    )?;
    super::args::share_with_ipc_group(transport, a.ipc_group.as_deref())?;
    let mut zenoh = None;
    if transport == vservo_ipc::Transport::Zenoh {
        if a.zenoh_connect.is_empty() && a.zenoh_listen.is_empty() {
            return Err(super::error::BadInput(
                "--transport zenoh: expected --zenoh-connect ENDPOINT (the supervisor's) or --zenoh-listen ENDPOINT".into(),
            )
            .into());
        }
        let links = vservo_ipc::ZenohLinks {
            listen: a.zenoh_listen.clone(),
            connect: a.zenoh_connect.clone(),
            router: false,
            tls,
            instance: None,
        };
        // A bad certificate is named before the scenario is loaded.
        vservo_ipc::check_zenoh(&links)?;
        zenoh = Some(links);
    }
    #[cfg(feature = "test-stages")]
    if a.fail_at_start {
        anyhow::bail!("failing at start as asked (--fail-at-start)");
    }
    #[cfg(feature = "test-stages")]
    if let Some(ms) = a.hog_after_ms {
        hog(ms, a.rt_priority);
    }
    Ok((a.scenario.load()?, Ports { transport, zenoh }))
}

/// A thread that takes the CPU it inherited under SCHED_FIFO and never
/// blocks, bounded to 5 s: what the supervisor's watchdog must survive.
#[cfg(feature = "test-stages")]
fn hog(after_ms: u64, priority: i32) {
    std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(after_ms));
        let _ = vservo_ipc::set_fifo(priority.max(1));
        let t0 = std::time::Instant::now();
        while t0.elapsed() < Duration::from_secs(5) {
            std::hint::spin_loop();
        }
    });
}

/// `vservo plant`.
pub fn plant(a: &StageArgs) -> Result<i32, Failure> {
    let (sc, ports) = start(a)?;
    let resume = a
        .resume
        .as_deref()
        .map(super::args::state_from_hex)
        .transpose()?;
    let opts = stage::plant::PlantOptions {
        resume,
        names: ServiceNames::new(&a.instance),
        mode: parse_mode(&a.mode)?,
        parent: a.parent,
        timer_slack_ns: a.timer_slack_ns,
        spin: Duration::from_micros(a.spin_us),
        record_every: a.record_every,
    };
    let node = ports.node("vservo-plant")?;
    let exit = stage::plant::run(&sc, &opts, &node)?;
    report_allocs(a)?;
    tracing::info!(
        last_step = exit.last_step,
        misses = exit.deadline_misses,
        "plant done"
    );
    Ok(EXIT_OK)
}

/// `vservo vision`.
pub fn vision(a: &StageArgs) -> Result<i32, Failure> {
    let (sc, ports) = start(a)?;
    stage::vision::run(
        &ports.node("vservo-vision")?,
        &sc,
        &ServiceNames::new(&a.instance),
        a.parent,
        Duration::from_micros(a.spin_us),
        parse_mode(&a.mode)?,
    )?;
    report_allocs(a)?;
    Ok(EXIT_OK)
}

/// `vservo controller`.
pub fn controller(a: &StageArgs) -> Result<i32, Failure> {
    let (sc, ports) = start(a)?;
    let law = a.scenario.law.as_deref().map(parse_law).transpose()?;
    stage::controller::run(
        &ports.node("vservo-controller")?,
        &sc,
        law,
        &ServiceNames::new(&a.instance),
        a.parent,
        Duration::from_micros(a.spin_us),
        parse_mode(&a.mode)?,
    )?;
    report_allocs(a)?;
    Ok(EXIT_OK)
}

/// The test build's `--alloc-report FILE`: the stage loop's steady window.
fn report_allocs(_a: &StageArgs) -> Result<()> {
    #[cfg(feature = "test-stages")]
    if let Some(path) = &_a.alloc_report {
        let json = serde_json::to_string(&vservo_runtime::allocs::window())?;
        std::fs::write(path, json)?;
    }
    Ok(())
}
