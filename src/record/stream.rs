//! Streaming over an MCAP file in bounded memory: the file is read in pieces through the
//! mcap crate's sans-io reader, one chunk decompressed at a time, so a recording of any size
//! replays in the memory of its largest chunk. A file cut short by a crash or kill yields
//! every record before the cut.

use super::RecordError;
use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader};
use std::io::{Read, Seek};
use std::path::Path;

/// What the stream hands to its visitor, in file order.
pub enum Item<'a> {
    Schema {
        id: u16,
        name: &'a str,
        encoding: &'a str,
        data: &'a [u8],
    },
    Channel {
        id: u16,
        schema_id: u16,
        topic: &'a str,
        encoding: &'a str,
    },
    Metadata(&'a mcap::records::Metadata),
    Message {
        channel_id: u16,
        sequence: u32,
        log_time: u64,
        publish_time: u64,
        data: &'a [u8],
    },
}

/// How the stream ended.
pub struct End {
    /// The file ends in a footer (it was closed properly and has a summary).
    pub complete: bool,
}

/// Calls `visit` on every schema, channel, metadata and message record of `path`. A visitor
/// error stops the stream and is returned.
pub fn for_each(
    path: &Path,
    mut visit: impl FnMut(Item<'_>) -> Result<(), RecordError>,
) -> Result<End, RecordError> {
    let p = path.display().to_string();
    let mut file = std::fs::File::open(path).map_err(|source| {
        RecordError::Io(crate::error::IoError {
            action: "open",
            path: p.clone(),
            source,
        })
    })?;
    let mut magic = [0u8; 8];
    let got = file.read(&mut magic).map_err(|source| {
        RecordError::Io(crate::error::IoError {
            action: "read",
            path: p.clone(),
            source,
        })
    })?;
    if got < 8 || magic != *mcap::MAGIC {
        return Err(RecordError::NotARecording {
            path: p,
            message: "no MCAP magic at the start".into(),
        });
    }
    file.rewind().map_err(|source| {
        RecordError::Io(crate::error::IoError {
            action: "read",
            path: p.clone(),
            source,
        })
    })?;
    // a chunk whose CRC fails is not read (a byte flipped on disk ends the stream at the last
    // good chunk), and no record may claim more than 1 GiB (a corrupt length must not ask for
    // an allocation the machine cannot make)
    let options = mcap::sans_io::linear_reader::LinearReaderOptions::default()
        .with_prevalidate_chunk_crcs(true)
        .with_record_length_limit(1 << 30);
    let mut reader = LinearReader::new_with_options(options);
    let mut complete = false;
    let mut at_eof = false;
    while let Some(event) = reader.next_event() {
        // a file cut short ends in a partial record: keep what came before it
        let Ok(event) = event else { break };
        match event {
            LinearReadEvent::ReadRequest(need) => {
                if at_eof {
                    break;
                }
                let n = file
                    .read(reader.insert(need.max(1 << 16)))
                    .map_err(|source| {
                        RecordError::Io(crate::error::IoError {
                            action: "read",
                            path: p.clone(),
                            source,
                        })
                    })?;
                at_eof = n == 0;
                reader.notify_read(n);
            }
            LinearReadEvent::Record { opcode, data } => {
                let Ok(record) = mcap::parse_record(opcode, data) else {
                    break;
                };
                match record {
                    Record::Schema { header, data } => visit(Item::Schema {
                        id: header.id,
                        name: &header.name,
                        encoding: &header.encoding,
                        data: &data,
                    })?,
                    Record::Channel(c) => visit(Item::Channel {
                        id: c.id,
                        schema_id: c.schema_id,
                        topic: &c.topic,
                        encoding: &c.message_encoding,
                    })?,
                    Record::Metadata(m) => visit(Item::Metadata(&m))?,
                    Record::Message { header, data } => visit(Item::Message {
                        channel_id: header.channel_id,
                        sequence: header.sequence,
                        log_time: header.log_time,
                        publish_time: header.publish_time,
                        data: &data,
                    })?,
                    Record::Footer(_) => complete = true,
                    _ => {}
                }
            }
        }
    }
    Ok(End { complete })
}

/// Whether the file at `path` ends as a closed MCAP file does: a footer record (opcode 0x02,
/// length 20) followed by the magic. It reads the last 37 bytes only, where `for_each` reads
/// the whole file (a sweep asks this of every task at each `run`, `slurm` and `plan`).
pub fn ends_closed(path: &Path) -> bool {
    use std::io::{Seek, SeekFrom};
    const FOOTER: usize = 1 + 8 + 20;
    let tail = || -> std::io::Result<[u8; FOOTER + 8]> {
        let mut f = std::fs::File::open(path)?;
        f.seek(SeekFrom::End(-((FOOTER + 8) as i64)))?;
        let mut buf = [0u8; FOOTER + 8];
        f.read_exact(&mut buf)?;
        Ok(buf)
    };
    tail().is_ok_and(|b| {
        b[0] == 0x02 && b[1..9] == 20u64.to_le_bytes() && b[FOOTER..] == *mcap::MAGIC
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_closed_recording_ends_closed_and_a_cut_one_does_not() {
        let sample =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("recordings/sample-diffusivity-square.mcap");
        assert!(ends_closed(&sample));
        assert!(for_each(&sample, |_| Ok(())).unwrap().complete);
        let bytes = std::fs::read(&sample).unwrap();
        let cut = std::env::temp_dir().join(format!("poresph-cut-{}.mcap", std::process::id()));
        for keep in [bytes.len() - 1, bytes.len() - 8, bytes.len() / 2, 10] {
            std::fs::write(&cut, &bytes[..keep]).unwrap();
            assert!(!ends_closed(&cut), "cut to {keep} bytes");
        }
        let _ = std::fs::remove_file(&cut);
        assert!(!ends_closed(Path::new("/nonexistent/poresph.mcap")));
    }
}
