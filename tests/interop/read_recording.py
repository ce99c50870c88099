"""Reads a poresph recording with the reference Python MCAP reader (pip: mcap, msgpack) and
prints what it found as JSON, so the Rust test can compare it with `poresph info`. With a
second argument, the foxglove.PointCloud JSON Schema published in npm's @foxglove/schemas
(see fetch_foxglove_schema.py), it validates every /viz/particles message against it
(pip: jsonschema) and compares it with the schema embedded in the recording."""
import base64
import json
import sys

import msgpack
from mcap.reader import make_reader

path = sys.argv[1]
published = None
if len(sys.argv) > 2:
    import jsonschema

    with open(sys.argv[2]) as f:
        published = json.load(f)
    validator = jsonschema.Draft202012Validator(published)
out = {"clouds_validated": 0, "cloud_errors": []}
with open(path, "rb") as f:
    reader = make_reader(f)
    summary = reader.get_summary()
    out["counts"] = {c.topic: summary.statistics.channel_message_counts.get(c.id, 0) for c in summary.channels.values()}
    out["compression"] = sorted({ci.compression for ci in summary.chunk_indexes})
    meta = {m.name: m.metadata for m in reader.iter_metadata()}
    out["schema_version"] = meta["poresph"]["schema_version"]
    out["scene_name"] = meta["poresph"]["scene_name"]
    out["schemas"] = sorted({(s.name, s.encoding) for s in summary.schemas.values()})
    last_diag = None
    particles = None
    cloud = None
    tracers = None
    for schema, channel, message in reader.iter_messages():
        if channel.topic == "/diagnostics":
            last_diag = json.loads(message.data)
        elif channel.topic == "/particles" and particles is None:
            particles = msgpack.unpackb(message.data)
        elif channel.topic == "/viz/particles":
            msg = json.loads(message.data)
            cloud = cloud or msg
            if published is not None:
                out["cloud_errors"] += [e.message for e in validator.iter_errors(msg)][:3]
                out["clouds_validated"] += 1
                out["embedded_schema_is_published"] = json.loads(schema.data) == published
        elif channel.topic == "/tracers":
            tracers = msgpack.unpackb(message.data)
    out["last_darcy_velocity"] = last_diag["darcy_velocity"]
    out["particles"] = len(particles["id"])
    out["particle_fields_equal_length"] = len({len(particles[k]) for k in ("id", "kind", "x", "y", "vx", "vy", "rho", "pressure", "mass")}) == 1
    data = base64.b64decode(cloud["data"])
    out["cloud_points"] = len(data) // cloud["point_stride"]
    out["cloud_fields"] = [f["name"] for f in cloud["fields"]]
    out["tracers"] = len(tracers["id"]) if tracers else 0
print(json.dumps(out))
