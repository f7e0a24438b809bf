//! One `episodes.mcap` per run: JSON messages with JSON-schema schemas, chunked, zstd,
//! with summary and indexes so that Foxglove seeks at once.
//!
//! Log time is the simulation clock laid end to end: training episode e spans
//! `[e T dt, (e + 1) T dt)`, evaluation episodes follow the last training episode.

use std::collections::{BTreeMap, VecDeque};
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use anyhow::Context;
use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions, Writer};
use serde::{Deserialize, Serialize};
use serde_json::{json, Value};

use super::schemas;
use crate::train::{EpisodeRecord, EvalEpisode, Level, Recorder, StepRecord, TrajectorySource};

/// Target positions kept in the trail line of the 3D scene.
const TRAIL: usize = 30;

/// The topics, in the order their channels are created.
#[derive(Debug, Clone, Copy)]
enum Topic {
    Episode,
    Eval,
    Trajectory,
    Scene,
    Transform,
    Log,
}

/// One encoded message, kept until the file is opened.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Message {
    topic: u8,
    sequence: u32,
    log_time: u64,
    data: Vec<u8>,
}

/// How far a recorder has got: the messages so far and its counters. A checkpoint stores it;
/// [`McapRecorder::resume`] continues from it, and the file ends up byte for byte the file an
/// uninterrupted run writes.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct McapPosition {
    messages: Vec<Message>,
    sequence: u32,
    eval_episodes_written: u64,
    clock_ns: u64,
}

/// Where messages go: memory until [`McapRecorder::open`], then the file.
enum Output {
    Memory(Vec<Message>),
    File {
        writer: Box<Writer<BufWriter<File>>>,
        channels: [u16; 6],
    },
}

/// Writes the MCAP file of one run. It keeps the messages in memory until it is opened (a run
/// opens it when training has ended), so that a killed run's stream survives in its checkpoint
/// and the file is only ever written whole, from the start.
pub struct McapRecorder {
    out: Output,
    config: Value,
    sequence: u32,
    episode_ns: u64,
    step_ns: u64,
    train_episodes: u64,
    train_p: f64,
    spec_return: bool,
    eval_episodes_written: u64,
    clock_ns: u64,
}

fn write_message(
    writer: &mut Writer<BufWriter<File>>,
    channel: u16,
    m: &Message,
) -> anyhow::Result<()> {
    let header = MessageHeader {
        channel_id: channel,
        sequence: m.sequence,
        log_time: m.log_time,
        publish_time: m.log_time,
    };
    writer.write_to_known_channel(&header, &m.data)?;
    Ok(())
}

fn stamp(ns: u64) -> Value {
    json!({ "sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000 })
}

/// A point of the vertical plane in Foxglove's 3D frame: (0, Y, -Z), so that +Z (down) is down.
fn point(p: [f64; 2]) -> Value {
    json!({ "x": 0.0, "y": round(p[0]), "z": round(-p[1]) })
}

fn round(v: f64) -> f64 {
    (v * 1e4).round() / 1e4
}

impl McapRecorder {
    /// A recorder for a run of `config` that keeps its messages in memory for now.
    pub fn new(config: &crate::config::Config) -> Self {
        Self::resume(config, McapPosition::default())
    }

    /// A recorder that continues from `position`.
    pub fn resume(config: &crate::config::Config, position: McapPosition) -> Self {
        let step_ns = (config.env.dt * 1e9).round() as u64;
        Self {
            out: Output::Memory(position.messages),
            config: config.recorded(),
            sequence: position.sequence,
            episode_ns: step_ns * config.env.steps_per_episode as u64,
            step_ns,
            train_episodes: config.train.episodes as u64,
            train_p: config.env.p,
            spec_return: config.train.spec_return,
            eval_episodes_written: position.eval_episodes_written,
            clock_ns: position.clock_ns,
        }
    }

    /// Creates `path` and writes the run's resolved config as the `config` metadata record.
    pub fn create(path: &Path, config: &crate::config::Config) -> anyhow::Result<Self> {
        let mut rec = Self::new(config);
        rec.open(path)?;
        Ok(rec)
    }

    /// Where the recorder stands, while its messages are still in memory.
    pub fn position(&self) -> Option<McapPosition> {
        match &self.out {
            Output::Memory(messages) => Some(McapPosition {
                messages: messages.clone(),
                sequence: self.sequence,
                eval_episodes_written: self.eval_episodes_written,
                clock_ns: self.clock_ns,
            }),
            Output::File { .. } => None,
        }
    }

    /// Creates `path` with the schemas, channels and the `config` metadata record, writes the
    /// messages kept so far, and sends every later message straight to it.
    pub fn open(&mut self, path: &Path) -> anyhow::Result<()> {
        let Output::Memory(messages) = &mut self.out else {
            anyhow::bail!("the MCAP file of this run is already open");
        };
        let messages = std::mem::take(messages);
        let file =
            File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
        let options = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            .profile("")
            .library("auvtrack");
        let mut writer = options.create(BufWriter::new(file))?;
        let mut channel = |topic: &str, schema: &str, body: Value| -> anyhow::Result<u16> {
            let id =
                writer.add_schema(schema, "jsonschema", serde_json::to_vec(&body)?.as_slice())?;
            Ok(writer.add_channel(id, topic, "json", &BTreeMap::new())?)
        };
        // In the order of `Topic`.
        let channels = [
            channel(
                "/episode",
                "auvtrack.Episode",
                schemas::episode(self.spec_return),
            )?,
            channel("/eval", "auvtrack.Evaluation", schemas::evaluation())?,
            channel("/trajectory", "auvtrack.Step", schemas::step())?,
            channel("/scene", "foxglove.SceneUpdate", schemas::scene_update())?,
            channel("/tf", "foxglove.FrameTransform", schemas::frame_transform())?,
            channel("/log", "foxglove.Log", schemas::log())?,
        ];
        let mut metadata = BTreeMap::new();
        metadata.insert("config".to_string(), serde_json::to_string(&self.config)?);
        writer.write_metadata(&Metadata {
            name: "config".into(),
            metadata,
        })?;
        for m in &messages {
            write_message(&mut writer, channels[m.topic as usize], m)?;
        }
        self.out = Output::File {
            writer: Box::new(writer),
            channels,
        };
        Ok(())
    }

    fn write(&mut self, topic: Topic, ns: u64, message: &Value) -> anyhow::Result<()> {
        self.sequence += 1;
        self.clock_ns = self.clock_ns.max(ns);
        let m = Message {
            topic: topic as u8,
            sequence: self.sequence,
            log_time: ns,
            data: serde_json::to_vec(message)?,
        };
        match &mut self.out {
            Output::Memory(messages) => messages.push(m),
            Output::File { writer, channels } => {
                write_message(writer, channels[m.topic as usize], &m)?
            }
        }
        Ok(())
    }

    /// Writes the summary, indexes and footer (opening the file first if needed).
    pub fn finish(self) -> anyhow::Result<()> {
        match self.out {
            Output::File { mut writer, .. } => {
                writer.finish()?;
                Ok(())
            }
            Output::Memory(_) => anyhow::bail!("finish: the MCAP file was never opened"),
        }
    }

    fn scene(&self, ns: u64, s: &StepRecord, trail: &VecDeque<[f64; 2]>) -> Value {
        let identity = json!({ "position": { "x": 0.0, "y": 0.0, "z": 0.0 }, "orientation": { "x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0 } });
        let sphere = |p: [f64; 2], d: f64, c: [f64; 3]| {
            json!({ "pose": { "position": point(p), "orientation": { "x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0 } },
                    "size": { "x": d, "y": d, "z": d }, "color": { "r": c[0], "g": c[1], "b": c[2], "a": 1.0 } })
        };
        let entity = |id: &str, spheres: Vec<Value>, lines: Vec<Value>| {
            json!({ "timestamp": stamp(ns), "frame_id": "world", "id": id, "lifetime": stamp(0), "frame_locked": false,
                    "metadata": [], "arrows": [], "cubes": [], "spheres": spheres, "cylinders": [], "lines": lines,
                    "triangles": [], "texts": [], "models": [] })
        };
        let trail_line = json!({ "type": 0, "pose": identity, "thickness": 0.02, "scale_invariant": false,
            "points": trail.iter().map(|p| point(*p)).collect::<Vec<_>>(),
            "color": { "r": 1.0, "g": 0.6, "b": 0.1, "a": 0.8 }, "colors": [], "indices": [] });
        json!({ "deletions": [], "entities": [
            entity("auv", vec![sphere(s.auv_position, 0.19, [0.2, 0.5, 1.0])], vec![]),
            entity("target", vec![sphere(s.target_position, 0.12, [1.0, 0.4, 0.1])], vec![trail_line]),
        ] })
    }
}

impl Recorder for McapRecorder {
    fn episode(&mut self, r: &EpisodeRecord) -> anyhow::Result<()> {
        // The sampler's fields sit beside the others, as in episodes.parquet.
        // The SPEC returns only where the run records them (`train.spec_return`), so that the
        // messages of every other run are what they always were.
        let mut msg = serde_json::to_value(r)?;
        let fields = msg.as_object_mut().expect("a record is an object");
        if let Some(Value::Object(sampler)) = fields.remove("sampler") {
            fields.extend(sampler);
        }
        // (shift_remove: `remove` would move the last field into the gap.)
        for key in ["return_spec", "return_spec_final"] {
            if fields.get(key).is_some_and(Value::is_null) {
                fields.shift_remove(key);
            }
        }
        let ns = (r.episode as u64 + 1) * self.episode_ns - 1;
        self.write(Topic::Episode, ns, &msg)
    }

    fn evaluation(&mut self, e: &EvalEpisode) -> anyhow::Result<()> {
        let ns = (self.train_episodes + self.eval_episodes_written) * self.episode_ns - 1;
        self.write(Topic::Eval, ns, &serde_json::to_value(e)?)
    }

    fn trajectory(&mut self, source: TrajectorySource, steps: &[StepRecord]) -> anyhow::Result<()> {
        let (kind, episode, p, base) = match source {
            TrajectorySource::Training { episode } => {
                ("training", episode, None, episode as u64 * self.episode_ns)
            }
            TrajectorySource::Evaluation { p, episode } => {
                let base = (self.train_episodes + self.eval_episodes_written) * self.episode_ns;
                self.eval_episodes_written += 1;
                ("evaluation", episode, Some(p), base)
            }
        };
        let mut trail = VecDeque::with_capacity(TRAIL);
        for s in steps {
            let ns = base + (s.t as u64 + 1) * self.step_ns;
            let mut msg = serde_json::to_value(s)?;
            msg["source"] = json!(kind);
            msg["episode"] = json!(episode);
            msg["p"] = json!(p.unwrap_or(self.train_p));
            self.write(Topic::Trajectory, ns, &msg)?;
            if trail.len() == TRAIL {
                trail.pop_front();
            }
            trail.push_back(s.target_position);
            let scene = self.scene(ns, s, &trail);
            self.write(Topic::Scene, ns, &scene)?;
            let tf = json!({ "timestamp": stamp(ns), "parent_frame_id": "world", "child_frame_id": "auv",
                "translation": point(s.auv_position), "rotation": { "x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0 } });
            self.write(Topic::Transform, ns, &tf)?;
        }
        Ok(())
    }

    fn log(&mut self, level: Level, message: &str) -> anyhow::Result<()> {
        let level = match level {
            Level::Info => 2,
            Level::Warning => 3,
            Level::Error => 4,
        };
        let ns = self.clock_ns;
        let msg = json!({ "timestamp": stamp(ns), "level": level, "message": message, "name": "auvtrack", "file": "", "line": 0 });
        self.write(Topic::Log, ns, &msg)
    }
}
