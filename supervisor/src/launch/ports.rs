//! The supervisor's ports on a run's services, and its numbered, recorded
//! commands.

use anyhow::Result;
use vservo_ipc::{Depth, FrameInbox, Inbox, Outbox};
use vservo_shm_types::{
    Command as Cmd, Features, GroundTruth, Hello, PlantState, ServiceNames, SupervisorStatus,
    Torque, monotonic_ns,
};

use crate::record::{Record, Recorder};

/// The supervisor's ports on the run's services.
pub struct Ports {
    pub(super) state_in: Inbox<PlantState>,
    pub(super) truth_in: Inbox<GroundTruth>,
    pub(super) features_in: Inbox<Features>,
    pub(super) torque_in: Inbox<Torque>,
    pub(super) hello_in: Inbox<Hello>,
    /// Every Nth frame, for the recording, from the service that loses none.
    pub(super) frame_in: Option<FrameInbox>,
    pub(super) command_out: Outbox<Cmd>,
    pub(super) status_out: Outbox<SupervisorStatus>,
    /// The command service read back: a command this process did not send
    /// is a foreign one, counted.
    pub(super) command_in: Inbox<Cmd>,
}

impl Ports {
    /// Opens every port on the run's services; frames (of `pixels` pixels)
    /// only when recorded.
    pub fn open(
        node: &vservo_ipc::IpcNode,
        names: &ServiceNames,
        frames: Option<usize>,
    ) -> Result<Self> {
        let d = Depth::Supervisor;
        Ok(Self {
            state_in: Inbox::open_polled(node, &names.plant_state, d)?,
            truth_in: Inbox::open_polled(node, &names.ground_truth, d)?,
            features_in: Inbox::open_polled(node, &names.features, d)?,
            torque_in: Inbox::open_polled(node, &names.torque, d)?,
            hello_in: Inbox::open(node, &names.hello, d)?,
            frame_in: match frames {
                Some(pixels) => Some(FrameInbox::open_frames(
                    node,
                    &names.camera_recorded,
                    Depth::Lossless,
                    pixels,
                    false,
                )?),
                None => None,
            },
            command_out: Outbox::open(node, &names.command)?,
            status_out: Outbox::open(node, &names.status)?,
            command_in: Inbox::open_polled(node, &names.command, d)?,
        })
    }

    /// Consumes the pending wake-ups of the polled services.
    pub fn drain_events(&self) -> Result<()> {
        self.torque_in.drain_events()?;
        self.state_in.drain_events()?;
        self.truth_in.drain_events()?;
        self.features_in.drain_events()?;
        self.command_in.drain_events()?;
        self.hello_in.drain_events()
    }

    /// Commands on the run's command service from another process than
    /// this one, since the last call.
    pub fn foreign_commands(&self) -> Result<u64> {
        let me = std::process::id();
        let mut n = 0;
        while let Some((_, from)) = self.command_in.take_from()? {
            if from.is_some_and(|p| p != me) {
                n += 1;
            }
        }
        Ok(n)
    }
}

/// Sends the supervisor's commands, numbered, and records each.
pub struct Commander<'a> {
    out: &'a Outbox<Cmd>,
    seq: u64,
}

impl<'a> Commander<'a> {
    /// Commands go out on `out`, numbered from 1.
    pub fn new(out: &'a Outbox<Cmd>) -> Self {
        Self { out, seq: 0 }
    }
}

impl Commander<'_> {
    /// Commands sent so far.
    pub fn sent(&self) -> u64 {
        self.seq
    }

    /// Sends command `kind` (a `CMD_*`) with its reason code.
    pub fn send(&mut self, kind: u32, reason: u32, rec: &mut Option<Recorder>) -> Result<()> {
        self.seq += 1;
        let c = Cmd {
            seq: self.seq,
            kind,
            reason,
        };
        self.out.send(&c)?;
        if let Some(r) = rec.as_mut() {
            r.push(Record::Command(c, monotonic_ns()));
        }
        Ok(())
    }
}
