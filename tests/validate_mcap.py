"""Reads every run's episodes.mcap with the official Python reader and checks it.

Usage: validate_mcap.py EXPERIMENT_DIR

- per-channel message counts in the summary equal the episode and step counts of the run;
- every JSON message validates against its channel's own JSON schema;
- foxglove.* messages also validate against Foxglove's published layouts, written here
  independently from Foxglove's documentation (field names, types, required fields);
- log times never decrease, and the resolved config is stored as a metadata record.
"""
import json
import pathlib
import sys

import jsonschema
from mcap.reader import make_reader

TIME = {"type": "object", "required": ["sec", "nsec"],
        "properties": {"sec": {"type": "integer", "minimum": 0},
                       "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}}}
VEC3 = {"type": "object", "required": ["x", "y", "z"],
        "properties": {k: {"type": "number"} for k in "xyz"}}
QUAT = {"type": "object", "required": ["x", "y", "z", "w"],
        "properties": {k: {"type": "number"} for k in "xyzw"}}
POSE = {"type": "object", "required": ["position", "orientation"],
        "properties": {"position": VEC3, "orientation": QUAT}}
COLOR = {"type": "object", "required": ["r", "g", "b", "a"],
         "properties": {k: {"type": "number", "minimum": 0, "maximum": 1} for k in "rgba"}}
SPHERE = {"type": "object", "required": ["pose", "size", "color"],
          "properties": {"pose": POSE, "size": VEC3, "color": COLOR}}
LINE = {"type": "object",
        "required": ["type", "pose", "thickness", "scale_invariant", "points", "color", "colors", "indices"],
        "properties": {"type": {"type": "integer", "enum": [0, 1, 2]}, "pose": POSE,
                       "thickness": {"type": "number"}, "scale_invariant": {"type": "boolean"},
                       "points": {"type": "array", "items": VEC3}, "color": COLOR,
                       "colors": {"type": "array", "items": COLOR},
                       "indices": {"type": "array", "items": {"type": "integer", "minimum": 0}}}}
ENTITY = {"type": "object",
          "required": ["timestamp", "frame_id", "id", "lifetime", "frame_locked", "metadata", "arrows",
                       "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models"],
          "properties": {"timestamp": TIME, "frame_id": {"type": "string"}, "id": {"type": "string"},
                         "lifetime": TIME, "frame_locked": {"type": "boolean"},
                         "metadata": {"type": "array"}, "spheres": {"type": "array", "items": SPHERE},
                         "lines": {"type": "array", "items": LINE},
                         **{k: {"type": "array"} for k in ["arrows", "cubes", "cylinders", "triangles", "texts", "models"]}}}
FOXGLOVE = {
    "foxglove.SceneUpdate": {"type": "object", "required": ["deletions", "entities"],
                             "properties": {"deletions": {"type": "array"},
                                            "entities": {"type": "array", "items": ENTITY}}},
    "foxglove.FrameTransform": {"type": "object",
                                "required": ["timestamp", "parent_frame_id", "child_frame_id", "translation", "rotation"],
                                "properties": {"timestamp": TIME, "parent_frame_id": {"type": "string"},
                                               "child_frame_id": {"type": "string"}, "translation": VEC3, "rotation": QUAT}},
    "foxglove.Log": {"type": "object", "required": ["timestamp", "level", "message", "name", "file", "line"],
                     "properties": {"timestamp": TIME, "level": {"type": "integer", "enum": [0, 1, 2, 3, 4, 5]},
                                    "message": {"type": "string"}, "name": {"type": "string"},
                                    "file": {"type": "string"}, "line": {"type": "integer", "minimum": 0}}},
}


def expected_counts(cfg):
    episodes = cfg["train"]["episodes"]
    every = cfg["train"]["trajectory_every"]
    steps = cfg["env"]["steps_per_episode"]
    recorded = sum(1 for e in range(episodes) if every > 0 and (e % every == 0 or e + 1 == episodes))
    evals = cfg["eval"]["episodes"] * len(cfg["eval"]["p"])
    traj = steps * (recorded + evals)
    return {"/episode": episodes, "/eval": evals, "/trajectory": traj, "/scene": traj, "/tf": traj}


def check_run(run: pathlib.Path) -> int:
    cfg = json.loads((run / "config.json").read_text())["config"]
    with open(run / "episodes.mcap", "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None, f"{run}: no summary"
        counts = {summary.channels[cid].topic: n for cid, n in summary.statistics.channel_message_counts.items()}
        for topic, n in expected_counts(cfg).items():
            assert counts.get(topic) == n, f"{run}: {topic} has {counts.get(topic)} messages, expected {n}"
        assert counts.get("/log", 0) >= 2, f"{run}: expected start and end log lines"
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        assert json.loads(metadata["config"]["config"]) == cfg, f"{run}: config metadata differs from config.json"
        validators = {}
        last = {}
        checked = 0
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            if channel.id not in validators:
                own = json.loads(schema.data)
                jsonschema.Draft202012Validator.check_schema(own)
                validators[channel.id] = [jsonschema.Draft202012Validator(own)]
                if schema.name in FOXGLOVE:
                    validators[channel.id].append(jsonschema.Draft202012Validator(FOXGLOVE[schema.name]))
            assert channel.message_encoding == "json" and schema.encoding == "jsonschema"
            body = json.loads(message.data)
            for v in validators[channel.id]:
                v.validate(body)
            assert message.log_time >= last.get(channel.id, 0), f"{run}: {channel.topic} goes back in time"
            last[channel.id] = message.log_time
            checked += 1
        assert checked == summary.statistics.message_count
        return checked


def main() -> None:
    root = pathlib.Path(sys.argv[1])
    runs = sorted(p for p in root.iterdir() if (p / "DONE").exists())
    assert runs, f"no finished runs under {root}"
    total = sum(check_run(r) for r in runs)
    print(f"validated {total} messages in {len(runs)} MCAP files")


if __name__ == "__main__":
    main()
