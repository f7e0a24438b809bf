//! JSON schemas of the MCAP channels: auvtrack's own, and Foxglove's published layouts.

use serde_json::{json, Value};

fn num() -> Value {
    json!({ "type": "number" })
}

fn num_or_null() -> Value {
    json!({ "type": ["number", "null"] })
}

fn int() -> Value {
    json!({ "type": "integer", "minimum": 0 })
}

fn vec2() -> Value {
    json!({ "type": "array", "items": { "type": "number" }, "minItems": 2, "maxItems": 2 })
}

fn object(title: &str, description: &str, props: Vec<(&str, Value)>, required: bool) -> Value {
    let names: Vec<&str> = props.iter().map(|(k, _)| *k).collect();
    let mut properties = serde_json::Map::new();
    for (k, v) in props {
        properties.insert(k.to_string(), v);
    }
    let mut o = json!({ "title": title, "description": description, "type": "object", "properties": properties });
    if required {
        o["required"] = json!(names);
    }
    o
}

/// `auvtrack.Episode`: one training episode (SPEC §3), plotted as `/episode.return`; with
/// `spec_return` (`train.spec_return`) also its returns under SPEC §1's reward.
pub fn episode(spec_return: bool) -> Value {
    let mut fields = vec![
        ("episode", int()),
        ("return", num()),
        ("return_final", num()),
    ];
    if spec_return {
        fields.extend([("return_spec", num()), ("return_spec_final", num())]);
    }
    let mut s = object(
        "auvtrack.Episode",
        "One training episode: returns, reward sums, learner and sampler state",
        [
            fields,
            vec![
                ("s_pos", num()),
                ("s_v", num()),
                ("s_a", num()),
                ("kappa", num()),
                ("final_distance", num()),
                ("critic_loss", num_or_null()),
                ("actor_q", num_or_null()),
                ("updates", int()),
                ("env_steps", int()),
                ("alpha", num_or_null()),
                ("beta", num_or_null()),
                ("offset_b", num_or_null()),
                ("priority_share", num_or_null()),
                ("mean_abs_td", num_or_null()),
                ("priority_spread", num_or_null()),
                ("priority_entropy", num_or_null()),
            ],
        ]
        .concat(),
        true,
    );
    s["$schema"] = json!("https://json-schema.org/draft/2020-12/schema");
    s
}

/// `auvtrack.Evaluation`: one evaluation episode of the trained actor, with Tables 3/4 metrics.
pub fn evaluation() -> Value {
    let metric = num_or_null;
    object(
        "auvtrack.Evaluation",
        "One evaluation episode (deterministic policy, evaluation start) and its controller metrics",
        vec![
            ("p", num()),
            ("episode", int()),
            ("return", num()),
            ("settling_time_y", metric()),
            ("settling_time_z", metric()),
            ("overshoot_y", metric()),
            ("overshoot_z", metric()),
            ("steady_state_error_y", metric()),
            ("steady_state_error_z", metric()),
            ("mean_abs_y", metric()),
            ("mean_abs_z", metric()),
            ("msd_y", metric()),
            ("msd_z", metric()),
        ],
        true,
    )
}

/// `auvtrack.Step`: one environment step of a recorded trajectory.
pub fn step() -> Value {
    object(
        "auvtrack.Step",
        "One step of the chase: relative position, AUV and target states, action, reward",
        vec![
            (
                "source",
                json!({ "type": "string", "enum": ["training", "evaluation"] }),
            ),
            ("episode", int()),
            ("p", num()),
            ("t", int()),
            ("time", num()),
            ("eta", vec2()),
            ("auv_position", vec2()),
            ("auv_velocity", vec2()),
            ("target_position", vec2()),
            ("target_velocity", vec2()),
            ("action", vec2()),
            ("reward", num()),
        ],
        true,
    )
}

fn time() -> Value {
    json!({
        "type": "object", "title": "time",
        "properties": {
            "sec": { "type": "integer", "minimum": 0 },
            "nsec": { "type": "integer", "minimum": 0, "maximum": 999999999 }
        }
    })
}

fn vector3() -> Value {
    json!({ "type": "object", "title": "foxglove.Vector3",
        "properties": { "x": { "type": "number" }, "y": { "type": "number" }, "z": { "type": "number" } } })
}

fn quaternion() -> Value {
    json!({ "type": "object", "title": "foxglove.Quaternion",
        "properties": { "x": { "type": "number" }, "y": { "type": "number" }, "z": { "type": "number" }, "w": { "type": "number" } } })
}

fn pose() -> Value {
    json!({ "type": "object", "title": "foxglove.Pose", "properties": { "position": vector3(), "orientation": quaternion() } })
}

fn color() -> Value {
    json!({ "type": "object", "title": "foxglove.Color",
        "properties": { "r": { "type": "number" }, "g": { "type": "number" }, "b": { "type": "number" }, "a": { "type": "number" } } })
}

/// `foxglove.SceneUpdate`, as Foxglove publishes it (the primitives this project emits are
/// spelled out; the other primitive lists are arrays of objects).
pub fn scene_update() -> Value {
    let sphere = json!({ "type": "object", "title": "foxglove.SpherePrimitive",
        "properties": { "pose": pose(), "size": vector3(), "color": color() } });
    let line = json!({ "type": "object", "title": "foxglove.LinePrimitive",
        "properties": {
            "type": { "type": "integer", "title": "foxglove.LineType", "oneOf": [
                { "title": "LINE_STRIP", "const": 0 }, { "title": "LINE_LOOP", "const": 1 }, { "title": "LINE_LIST", "const": 2 } ] },
            "pose": pose(),
            "thickness": { "type": "number" },
            "scale_invariant": { "type": "boolean" },
            "points": { "type": "array", "items": { "type": "object", "title": "foxglove.Point3",
                "properties": { "x": { "type": "number" }, "y": { "type": "number" }, "z": { "type": "number" } } } },
            "color": color(),
            "colors": { "type": "array", "items": color() },
            "indices": { "type": "array", "items": { "type": "integer", "minimum": 0 } }
        } });
    let any_list = || json!({ "type": "array", "items": { "type": "object" } });
    json!({
        "title": "foxglove.SceneUpdate",
        "description": "An update to the entities displayed in a 3D scene",
        "$comment": "Generated by auvtrack from Foxglove's published schema layout",
        "type": "object",
        "properties": {
            "deletions": { "type": "array", "items": { "type": "object", "title": "foxglove.SceneEntityDeletion",
                "properties": { "timestamp": time(), "type": { "type": "integer" }, "id": { "type": "string" } } } },
            "entities": { "type": "array", "items": { "type": "object", "title": "foxglove.SceneEntity",
                "properties": {
                    "timestamp": time(),
                    "frame_id": { "type": "string" },
                    "id": { "type": "string" },
                    "lifetime": time(),
                    "frame_locked": { "type": "boolean" },
                    "metadata": { "type": "array", "items": { "type": "object", "title": "foxglove.KeyValuePair",
                        "properties": { "key": { "type": "string" }, "value": { "type": "string" } } } },
                    "arrows": any_list(), "cubes": any_list(),
                    "spheres": { "type": "array", "items": sphere },
                    "cylinders": any_list(),
                    "lines": { "type": "array", "items": line },
                    "triangles": any_list(), "texts": any_list(), "models": any_list()
                } } }
        }
    })
}

/// `foxglove.FrameTransform`.
pub fn frame_transform() -> Value {
    json!({
        "title": "foxglove.FrameTransform",
        "description": "A transform between two reference frames in 3D space",
        "type": "object",
        "properties": {
            "timestamp": time(),
            "parent_frame_id": { "type": "string" },
            "child_frame_id": { "type": "string" },
            "translation": vector3(),
            "rotation": quaternion()
        }
    })
}

/// `foxglove.Log`.
pub fn log() -> Value {
    json!({
        "title": "foxglove.Log",
        "description": "A log message",
        "type": "object",
        "properties": {
            "timestamp": time(),
            "level": { "type": "integer", "title": "foxglove.LogLevel", "oneOf": [
                { "title": "UNKNOWN", "const": 0 }, { "title": "DEBUG", "const": 1 }, { "title": "INFO", "const": 2 },
                { "title": "WARNING", "const": 3 }, { "title": "ERROR", "const": 4 }, { "title": "FATAL", "const": 5 } ] },
            "message": { "type": "string" },
            "name": { "type": "string" },
            "file": { "type": "string" },
            "line": { "type": "integer", "minimum": 0 }
        }
    })
}
