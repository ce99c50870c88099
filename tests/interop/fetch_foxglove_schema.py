"""Fetches the foxglove.PointCloud JSON Schema as published in the npm package
@foxglove/schemas (pinned version), straight from the npm registry, and writes it to
OUTDIR/PointCloud.json. The package ships its JSON Schemas as a JavaScript module whose
exported objects are JSON literals; this takes the PointCloud one out.

usage: fetch_foxglove_schema.py OUTDIR [VERSION]
"""
import io
import json
import os
import sys
import tarfile
import urllib.request

out_dir = sys.argv[1]
version = sys.argv[2] if len(sys.argv) > 2 else "2.1.0"
url = f"https://registry.npmjs.org/@foxglove/schemas/-/schemas-{version}.tgz"
with urllib.request.urlopen(url, timeout=60) as r:
    tgz = r.read()
with tarfile.open(fileobj=io.BytesIO(tgz), mode="r:gz") as tar:
    js = tar.extractfile("package/dist/jsonschema/index.js").read().decode()

marker = "exports.PointCloud = {"
start = js.index(marker) + len(marker) - 1
# the object literal ends at its matching brace (strings in it hold no braces that matter,
# but skip them anyway)
depth, i, in_str = 0, start, False
while True:
    ch = js[i]
    if in_str:
        if ch == "\\":
            i += 1
        elif ch == '"':
            in_str = False
    elif ch == '"':
        in_str = True
    elif ch == "{":
        depth += 1
    elif ch == "}":
        depth -= 1
        if depth == 0:
            break
    i += 1
schema = json.loads(js[start : i + 1])
os.makedirs(out_dir, exist_ok=True)
with open(os.path.join(out_dir, "PointCloud.json"), "w") as f:
    json.dump(schema, f, indent=2)
with open(os.path.join(out_dir, "VERSION"), "w") as f:
    f.write(f"@foxglove/schemas {version}\n")
print(f"foxglove.PointCloud from @foxglove/schemas {version} -> {out_dir}/PointCloud.json")
