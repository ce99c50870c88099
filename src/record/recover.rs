//! `poresph recover`: rewrites a recording cut short by a crash or kill (no summary, maybe a
//! partial last chunk) into a complete file with summary and indexes, keeping every record
//! that was fully written.

use super::stream::{self, Item};
use super::writer::open_writer;
use super::RecordError;
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// What `recover` copied.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Recovered {
    pub messages: u64,
    /// Whether the source already had a summary.
    pub source_complete: bool,
}

pub fn recover(src: &Path, dst: &Path) -> Result<Recovered, RecordError> {
    let d = dst.display().to_string();
    if src
        .canonicalize()
        .ok()
        .is_some_and(|s| dst.canonicalize().ok().is_some_and(|t| s == t))
    {
        return Err(RecordError::Io(crate::error::IoError {
            action: "write the recovered file over its source",
            path: d,
            source: std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                "give a different output path",
            ),
        }));
    }
    let file = std::fs::File::create(dst).map_err(|source| {
        RecordError::Io(crate::error::IoError {
            action: "create",
            path: d.clone(),
            source,
        })
    })?;
    let mcap_err = |e: mcap::McapError| RecordError::Mcap {
        path: d.clone(),
        message: e.to_string(),
    };
    let mut w = open_writer(file).map_err(mcap_err)?;
    let (mut schemas, mut channels) = (BTreeSet::new(), BTreeSet::new());
    let mut messages = 0u64;
    let mut saw_metadata = false;
    let none = BTreeMap::new();
    let end = stream::for_each(src, |item| {
        match item {
            // chunks repeat the schemas and channels they use: add each once
            Item::Schema {
                id,
                name,
                encoding,
                data,
            } => {
                if schemas.insert(id) {
                    w.add_schema_with_id(id, name, encoding, data)
                        .map_err(mcap_err)?;
                }
            }
            Item::Channel {
                id,
                schema_id,
                topic,
                encoding,
            } => {
                if channels.insert(id) {
                    w.add_channel_with_id(id, schema_id, topic, encoding, &none)
                        .map_err(mcap_err)?;
                }
            }
            Item::Metadata(m) => {
                if m.name == "poresph" {
                    super::reader::check_version(&src.display().to_string(), &m.metadata)?;
                    saw_metadata = true;
                }
                w.write_metadata(m).map_err(mcap_err)?;
            }
            Item::Message {
                channel_id,
                sequence,
                log_time,
                publish_time,
                data,
            } => {
                if channels.contains(&channel_id) {
                    let header = mcap::records::MessageHeader {
                        channel_id,
                        sequence,
                        log_time,
                        publish_time,
                    };
                    w.write_to_known_channel(&header, data).map_err(mcap_err)?;
                    messages += 1;
                }
            }
        }
        Ok(())
    })?;
    if !saw_metadata {
        return Err(RecordError::NotARecording {
            path: src.display().to_string(),
            message: "no 'poresph' metadata record".into(),
        });
    }
    w.finish().map_err(mcap_err)?;
    Ok(Recovered {
        messages,
        source_complete: end.complete,
    })
}
