//! `vservo inspect`: a recording's channels, schemas and counts, streamed.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::Result;

/// Not an MCAP file (exit code 2: the input is wrong, not the tool).
#[derive(Debug, thiserror::Error)]
#[error("{path}: not an MCAP file ({why})")]
pub struct NotMcap {
    /// The file.
    pub path: String,
    /// What is wrong with it.
    pub why: String,
}

/// Reads every record of the recording at `path` in one pass with bounded
/// memory (a streaming reader fed 64 KiB at a time, every record's length
/// checked against the file's size, so a corrupt length can neither abort
/// nor allocate beyond the file), handing each to `on`. A recording cut
/// short (its writer was killed) is read up to where it ends: the reason
/// it ends early is returned. `inspect` and `replay` both read this way.
pub fn stream(
    path: &Path,
    mut on: impl FnMut(mcap::records::Record<'_>) -> Result<()>,
) -> Result<Option<String>> {
    use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
    use std::io::Read;
    let not_mcap = |why: String| NotMcap {
        path: path.display().to_string(),
        why,
    };
    let mut file =
        vservo_model::bounded::open_regular(path).map_err(|e| not_mcap(e.to_string()))?;
    let size = file.metadata().map(|m| m.len()).unwrap_or(0);
    let mut magic = [0u8; 8];
    if file.read_exact(&mut magic).is_err() || magic != mcap::MAGIC {
        return Err(not_mcap(format!("{size} bytes without the MCAP magic")).into());
    }
    let limit = usize::try_from(size).unwrap_or(usize::MAX);
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_skip_start_magic(true)
            .with_record_length_limit(limit),
    );
    while let Some(event) = reader.next_event() {
        match event {
            Ok(LinearReadEvent::ReadRequest(need)) => {
                let buf = reader.insert(need.min(1 << 16));
                let n = file.read(buf)?;
                reader.notify_read(n);
            }
            Ok(LinearReadEvent::Record { opcode, data }) => {
                match mcap::parse_record(opcode, data) {
                    Ok(r) => on(r)?,
                    Err(e) => return Ok(Some(e.to_string())),
                }
            }
            Err(e) => return Ok(Some(e.to_string())),
        }
    }
    Ok(None)
}

/// Channels, schemas and message counts of a recording, read with
/// [`stream`]. A recording cut short is read up to where it ends.
pub fn inspect(path: &Path) -> Result<String> {
    let mut channels: BTreeMap<u16, (String, u16, String)> = BTreeMap::new();
    let mut schemas: BTreeMap<u16, String> = BTreeMap::new();
    let mut counts: BTreeMap<u16, u64> = BTreeMap::new();
    let (mut total, mut first, mut last) = (0u64, u64::MAX, 0u64);
    let ended = stream(path, |r| {
        match r {
            mcap::records::Record::Schema { header, .. } => {
                schemas.insert(header.id, format!("{} ({})", header.name, header.encoding));
            }
            mcap::records::Record::Channel(c) => {
                channels.insert(c.id, (c.topic, c.schema_id, c.message_encoding));
            }
            mcap::records::Record::Message { header, .. } => {
                *counts.entry(header.channel_id).or_insert(0) += 1;
                total += 1;
                first = first.min(header.log_time);
                last = last.max(header.log_time);
            }
            _ => {}
        }
        Ok(())
    })?;
    let mut out = format!("{}\n", path.display());
    let span = if total > 0 {
        (last - first) as f64 * 1e-9
    } else {
        0.0
    };
    out += &format!(
        "  {total} messages, {} channels, {span:.3} s\n",
        channels.len()
    );
    if let Some(e) = ended {
        out += &format!("  cut short ({e}): {total} messages recovered up to there\n");
    }
    out += &format!(
        "  {:<28} {:<26} {:<10} {:>10}\n",
        "topic", "schema", "encoding", "messages"
    );
    for (id, (topic, schema_id, encoding)) in &channels {
        let schema = schemas.get(schema_id).map_or("", |s| s.as_str());
        let n = counts.get(id).copied().unwrap_or(0);
        out += &format!("  {topic:<28} {schema:<26} {encoding:<10} {n:>10}\n");
    }
    Ok(out)
}
