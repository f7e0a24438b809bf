//! One `episodes.mcap` per run: JSON messages with JSON-schema schemas, chunked, zstd,
//! with summary and indexes so that Foxglove seeks at once.
//!
//! Log time is the simulation clock laid end to end: training episode e spans
//! `[e T dt, (e + 1) T dt)`, evaluation episodes follow the last training episode.

use std::collections::{BTreeMap, VecDeque};
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;
use std::time::Instant;

use anyhow::Context;
use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions, Writer};
use serde_json::{json, Value};

use super::schemas;
use crate::train::{EpisodeRecord, EvalEpisode, Level, Recorder, StepRecord, TrajectorySource};

/// Target positions kept in the trail line of the 3D scene.
const TRAIL: usize = 30;

struct Channels {
    episode: u16,
    eval: u16,
    trajectory: u16,
    scene: u16,
    transform: u16,
    log: u16,
}

/// Writes the MCAP file of one run.
pub struct McapRecorder {
    writer: Writer<BufWriter<File>>,
    ch: Channels,
    sequence: u32,
    episode_ns: u64,
    step_ns: u64,
    train_episodes: u64,
    train_p: f64,
    eval_episodes_written: u64,
    clock_ns: u64,
    last_wall: Instant,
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
    /// Creates `path` and writes the run's resolved config as the `config` metadata record.
    pub fn create(path: &Path, config: &crate::config::Config) -> anyhow::Result<Self> {
        let (train_episodes, steps, dt) = (
            config.train.episodes,
            config.env.steps_per_episode,
            config.env.dt,
        );
        let train_p = config.env.p;
        let config = config.to_value();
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
        let ch = Channels {
            episode: channel("/episode", "auvtrack.Episode", schemas::episode())?,
            eval: channel("/eval", "auvtrack.Evaluation", schemas::evaluation())?,
            trajectory: channel("/trajectory", "auvtrack.Step", schemas::step())?,
            scene: channel("/scene", "foxglove.SceneUpdate", schemas::scene_update())?,
            transform: channel("/tf", "foxglove.FrameTransform", schemas::frame_transform())?,
            log: channel("/log", "foxglove.Log", schemas::log())?,
        };
        let mut metadata = BTreeMap::new();
        metadata.insert("config".to_string(), serde_json::to_string(&config)?);
        writer.write_metadata(&Metadata {
            name: "config".into(),
            metadata,
        })?;
        let step_ns = (dt * 1e9).round() as u64;
        Ok(Self {
            writer,
            ch,
            sequence: 0,
            episode_ns: step_ns * steps as u64,
            step_ns,
            train_episodes: train_episodes as u64,
            train_p,
            eval_episodes_written: 0,
            clock_ns: 0,
            last_wall: Instant::now(),
        })
    }

    fn write(&mut self, channel: u16, ns: u64, message: &Value) -> anyhow::Result<()> {
        self.sequence += 1;
        let header = MessageHeader {
            channel_id: channel,
            sequence: self.sequence,
            log_time: ns,
            publish_time: ns,
        };
        self.clock_ns = self.clock_ns.max(ns);
        self.writer
            .write_to_known_channel(&header, &serde_json::to_vec(message)?)?;
        Ok(())
    }

    /// Writes the summary, indexes and footer.
    pub fn finish(mut self) -> anyhow::Result<()> {
        self.writer.finish()?;
        Ok(())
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
        let mut msg = serde_json::to_value(r)?;
        msg["wall_time_s"] = json!(self.last_wall.elapsed().as_secs_f64());
        self.last_wall = Instant::now();
        let ns = (r.episode as u64 + 1) * self.episode_ns - 1;
        self.write(self.ch.episode, ns, &msg)
    }

    fn evaluation(&mut self, e: &EvalEpisode) -> anyhow::Result<()> {
        let ns = (self.train_episodes + self.eval_episodes_written) * self.episode_ns - 1;
        self.write(self.ch.eval, ns, &serde_json::to_value(e)?)
    }

    fn trajectory(
        &mut self,
        source: TrajectorySource,
        _start: [f64; 2],
        steps: &[StepRecord],
    ) -> anyhow::Result<()> {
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
            self.write(self.ch.trajectory, ns, &msg)?;
            if trail.len() == TRAIL {
                trail.pop_front();
            }
            trail.push_back(s.target_position);
            let scene = self.scene(ns, s, &trail);
            self.write(self.ch.scene, ns, &scene)?;
            let tf = json!({ "timestamp": stamp(ns), "parent_frame_id": "world", "child_frame_id": "auv",
                "translation": point(s.auv_position), "rotation": { "x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0 } });
            self.write(self.ch.transform, ns, &tf)?;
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
        self.write(self.ch.log, ns, &msg)
    }
}
