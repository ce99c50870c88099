use super::*;
use crate::data::{
    ConcentrationMsg, Diagnostics, DiffusionDiagnostics, EventKind, EventMsg, ParticlesMsg,
    TracersMsg,
};
use base64::Engine;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::time::{Duration, Instant};

/// An MCAP writer with the settings every poresph file uses: zstd chunks of at most 4 MiB,
/// with summary and indexes.
pub(crate) fn open_writer(file: File) -> mcap::McapResult<mcap::Writer<BufWriter<File>>> {
    mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .profile("poresph")
        .library(concat!("poresph ", env!("CARGO_PKG_VERSION")))
        .chunk_size(Some(4 << 20))
        .create(BufWriter::new(file))
}

/// Writes a run into an MCAP file as it goes. Chunks are closed at least once a second of wall
/// time, so a crash or kill loses at most the last second.
pub struct Recorder {
    writer: Option<mcap::Writer<BufWriter<File>>>,
    path: String,
    /// Channel id of each topic this recording has.
    ch: BTreeMap<&'static str, u16>,
    seq: u32,
    last_flush: Instant,
    /// First error met while writing (reported at `finish`; a recorder never stops a run).
    error: Option<RecordError>,
    counts: BTreeMap<&'static str, u64>,
}

impl Recorder {
    /// A recording of `scene` with (fluid, boundary) particle counts and more entries for the
    /// 'poresph' metadata record. Its channels are those of the scene's physics.
    pub fn create_with_metadata(
        path: &std::path::Path,
        scene: &crate::Resolved,
        counts: (usize, usize),
        extra: BTreeMap<String, String>,
    ) -> Result<Self, RecordError> {
        let p = path.display().to_string();
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|source| {
                RecordError::Io(crate::error::IoError {
                    action: "create the folder of",
                    path: p.clone(),
                    source,
                })
            })?;
        }
        let file = File::create(path).map_err(|source| {
            RecordError::Io(crate::error::IoError {
                action: "create",
                path: p.clone(),
                source,
            })
        })?;
        let mcap_err = |e: mcap::McapError| RecordError::Mcap {
            path: p.clone(),
            message: e.to_string(),
        };
        let mut w = open_writer(file).map_err(mcap_err)?;
        let none = BTreeMap::new();
        let chan = |w: &mut mcap::Writer<_>,
                    topic: &str,
                    schema: &str,
                    name: &str,
                    enc: &str|
         -> Result<u16, RecordError> {
            let sid = w
                .add_schema(name, "jsonschema", schema.as_bytes())
                .map_err(mcap_err)?;
            w.add_channel(sid, topic, enc, &none).map_err(mcap_err)
        };
        let topics: &[(&'static str, &str, &str, &str)] = match scene.physics {
            crate::scene::Physics::Dispersion => &[
                (
                    TOPIC_DIAGNOSTICS,
                    SCHEMA_DIAGNOSTICS,
                    "poresph.Diagnostics",
                    "json",
                ),
                (
                    TOPIC_PARTICLES,
                    SCHEMA_PARTICLES,
                    "poresph.Particles",
                    "msgpack",
                ),
                (
                    TOPIC_CONCENTRATION,
                    SCHEMA_CONCENTRATION,
                    "poresph.Concentration",
                    "msgpack",
                ),
                (TOPIC_VIZ, SCHEMA_POINTCLOUD, "foxglove.PointCloud", "json"),
                (TOPIC_EVENTS, SCHEMA_EVENTS, "poresph.Event", "json"),
            ],
            crate::scene::Physics::Flow => &[
                (
                    TOPIC_DIAGNOSTICS,
                    SCHEMA_DIAGNOSTICS,
                    "poresph.Diagnostics",
                    "json",
                ),
                (
                    TOPIC_PARTICLES,
                    SCHEMA_PARTICLES,
                    "poresph.Particles",
                    "msgpack",
                ),
                (TOPIC_TRACERS, SCHEMA_TRACERS, "poresph.Tracers", "msgpack"),
                (TOPIC_VIZ, SCHEMA_POINTCLOUD, "foxglove.PointCloud", "json"),
                (TOPIC_EVENTS, SCHEMA_EVENTS, "poresph.Event", "json"),
            ],
            crate::scene::Physics::Diffusion => &[
                (
                    TOPIC_TRANSPORT,
                    SCHEMA_TRANSPORT,
                    "poresph.Transport",
                    "json",
                ),
                (
                    TOPIC_CONCENTRATION,
                    SCHEMA_CONCENTRATION,
                    "poresph.Concentration",
                    "msgpack",
                ),
                (TOPIC_VIZ, SCHEMA_POINTCLOUD, "foxglove.PointCloud", "json"),
                (TOPIC_EVENTS, SCHEMA_EVENTS, "poresph.Event", "json"),
            ],
        };
        let mut topics = topics.to_vec();
        if scene.transport.as_ref().is_some_and(|t| t.cell_problem) {
            topics.insert(
                topics.len() - 2,
                (
                    TOPIC_CELL_PROBLEM,
                    SCHEMA_CELL_PROBLEM,
                    "poresph.CellProblem",
                    "json",
                ),
            );
        }
        let mut ch = BTreeMap::new();
        for &(topic, schema, name, enc) in &topics {
            ch.insert(topic, chan(&mut w, topic, schema, name, enc)?);
        }
        let scene_json = scene.to_json();
        let mut meta = BTreeMap::new();
        meta.insert("schema_version".to_string(), SCHEMA_VERSION.to_string());
        meta.insert("program".to_string(), "poresph".to_string());
        meta.insert("version".to_string(), env!("CARGO_PKG_VERSION").to_string());
        meta.insert("scene_name".to_string(), scene.name.clone());
        meta.insert("scene_toml".to_string(), scene.to_toml());
        meta.insert("scene_json".to_string(), scene_json);
        meta.insert("particles_fluid".to_string(), counts.0.to_string());
        meta.insert("particles_boundary".to_string(), counts.1.to_string());
        meta.extend(extra);
        // a pixel (voxel) medium's picture (volume) travels with the recording, ahead of the scene that names it,
        // so that the recording resolves again without the file
        if let Some((name, bytes)) = scene.medium_file() {
            use base64::Engine as _;
            let mut media = BTreeMap::new();
            media.insert("name".to_string(), name.to_string());
            media.insert(
                "bytes_base64".to_string(),
                base64::engine::general_purpose::STANDARD.encode(bytes),
            );
            w.write_metadata(&mcap::records::Metadata {
                name: MEDIA_METADATA.into(),
                metadata: media,
            })
            .map_err(mcap_err)?;
        }
        w.write_metadata(&mcap::records::Metadata {
            name: "poresph".into(),
            metadata: meta,
        })
        .map_err(mcap_err)?;
        Ok(Recorder {
            writer: Some(w),
            path: p,
            ch,
            seq: 0,
            last_flush: Instant::now(),
            error: None,
            counts: BTreeMap::new(),
        })
    }

    fn put(&mut self, topic: &'static str, time: f64, data: &[u8]) {
        self.put_at(topic, log_time(time), data)
    }

    fn put_at(&mut self, topic: &'static str, ns: u64, data: &[u8]) {
        let Some(&channel) = self.ch.get(topic) else {
            return;
        };
        let Some(w) = self.writer.as_mut() else {
            return;
        };
        self.seq += 1;
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.seq,
            log_time: ns,
            publish_time: ns,
        };
        if let Err(e) = w.write_to_known_channel(&header, data) {
            self.error.get_or_insert(RecordError::Mcap {
                path: self.path.clone(),
                message: e.to_string(),
            });
        }
        *self.counts.entry(topic).or_insert(0) += 1;
        if self.last_flush.elapsed() >= Duration::from_secs(1) {
            if let Err(e) = w.flush() {
                self.error.get_or_insert(RecordError::Mcap {
                    path: self.path.clone(),
                    message: e.to_string(),
                });
            }
            self.last_flush = Instant::now();
        }
    }

    /// Copies into this recording the messages of `src` up to the time of the snapshot a
    /// resumed run starts from (`until`, s), stopping early at the earlier run's 'finished'
    /// event: what a run writes when it ends (the event, an off-interval tracer record and
    /// snapshot) is not part of its continuation. Returns the number of messages copied.
    pub fn copy_until(&mut self, src: &std::path::Path, until: f64) -> Result<u64, RecordError> {
        let until = log_time(until);
        let mut topics: BTreeMap<u16, String> = BTreeMap::new();
        let (mut done, mut copied) = (false, 0u64);
        super::stream::for_each(src, |item| {
            match item {
                super::stream::Item::Channel { id, topic, .. } => {
                    topics.insert(id, topic.to_string());
                }
                super::stream::Item::Message {
                    channel_id,
                    log_time,
                    data,
                    ..
                } if !done && log_time <= until => {
                    let Some(topic) = topics.get(&channel_id) else {
                        return Ok(());
                    };
                    let Some(name) = self.ch.keys().find(|k| **k == topic.as_str()).copied() else {
                        return Ok(());
                    };
                    if name == TOPIC_EVENTS
                        && serde_json::from_slice::<EventMsg>(data).is_ok_and(|e| {
                            matches!(e.kind, EventKind::Finished | EventKind::Interrupted)
                        })
                    {
                        done = true;
                        return Ok(());
                    }
                    self.put_at(name, log_time, data);
                    copied += 1;
                }
                _ => {}
            }
            Ok(())
        })?;
        Ok(copied)
    }

    pub fn diagnostics(&mut self, d: &Diagnostics) {
        let data = serde_json::to_vec(d).unwrap_or_default();
        self.put(TOPIC_DIAGNOSTICS, d.time, &data);
    }

    pub fn particles(&mut self, msg: &ParticlesMsg) {
        let data = rmp_serde::to_vec_named(msg).unwrap_or_default();
        self.put(TOPIC_PARTICLES, msg.time, &data);
    }

    pub fn tracers(&mut self, msg: &TracersMsg) {
        let data = rmp_serde::to_vec_named(msg).unwrap_or_default();
        self.put(TOPIC_TRACERS, msg.time, &data);
    }

    /// A foxglove.PointCloud (JSON, base64 data) of float32 columns, x and y first.
    pub fn point_cloud(&mut self, time: f64, cols: &[(&str, Vec<f32>)]) {
        let n = cols.first().map_or(0, |c| c.1.len());
        let stride = 4 * cols.len();
        let mut bytes = Vec::with_capacity(n * stride);
        for i in 0..n {
            for c in cols {
                bytes.extend_from_slice(&c.1[i].to_le_bytes());
            }
        }
        let ns = log_time(time);
        let fields: Vec<_> = cols
            .iter()
            .enumerate()
            .map(|(k, c)| serde_json::json!({"name": c.0, "offset": 4 * k, "type": 7}))
            .collect();
        let msg = serde_json::json!({
            "timestamp": {"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000},
            "frame_id": "cell",
            "pose": {"position": {"x": 0.0, "y": 0.0, "z": 0.0}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
            "point_stride": stride,
            "fields": fields,
            "data": base64::engine::general_purpose::STANDARD.encode(&bytes),
        });
        let data = serde_json::to_vec(&msg).unwrap_or_default();
        self.put(TOPIC_VIZ, time, &data);
    }

    /// A /transport record (diffusion runs).
    pub fn transport(&mut self, d: &DiffusionDiagnostics) {
        let data = serde_json::to_vec(d).unwrap_or_default();
        self.put(TOPIC_TRANSPORT, d.time, &data);
    }

    /// A /concentration snapshot (diffusion runs).
    pub fn concentration(&mut self, msg: &ConcentrationMsg) {
        let data = rmp_serde::to_vec_named(msg).unwrap_or_default();
        self.put(TOPIC_CONCENTRATION, msg.time, &data);
    }

    /// The solved cell problem (dispersion scenes with transport.problem = "cell").
    pub fn cell_problem(&mut self, msg: &crate::data::CellProblemMsg) {
        let data = serde_json::to_vec(msg).unwrap_or_default();
        self.put(TOPIC_CELL_PROBLEM, msg.time, &data);
    }

    pub fn event_at(&mut self, time: f64, step: u64, kind: EventKind, message: &str) {
        let msg = EventMsg {
            time,
            step,
            kind,
            message: message.to_string(),
        };
        let data = serde_json::to_vec(&msg).unwrap_or_default();
        self.put(TOPIC_EVENTS, time, &data);
    }

    /// The first write error, in words, while the run goes on (None: every write so far landed).
    pub fn failure(&self) -> Option<String> {
        self.error.as_ref().map(|e| e.to_string())
    }

    /// Messages written so far, per topic.
    pub fn counts(&self) -> &BTreeMap<&'static str, u64> {
        &self.counts
    }

    /// Writes the summary and indexes and closes the file.
    pub fn finish(&mut self) -> Result<(), RecordError> {
        if let Some(mut w) = self.writer.take() {
            w.finish().map_err(|e| RecordError::Mcap {
                path: self.path.clone(),
                message: e.to_string(),
            })?;
        }
        match self.error.take() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        let _ = self.finish();
    }
}
