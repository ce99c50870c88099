#!/usr/bin/env python3
"""Copies the generated verify tables (docs/verify/NAME.md, the output of
`poresph verify [--full] --markdown`) into docs/verification.md between its
<!-- verify:NAME --> markers. tests/suite/docs.rs fails when they differ."""
import pathlib, re, sys

root = pathlib.Path(__file__).resolve().parents[2]
doc = root / "docs/verification.md"
text = doc.read_text()
for src in sorted((root / "docs/verify").glob("*.md")):
    tier = src.stem
    body = src.read_text()
    pattern = re.compile(rf"(<!-- verify:{tier} -->\n).*?(<!-- /verify:{tier} -->)", re.S)
    if not pattern.search(text):
        sys.exit(f"docs/verification.md has no <!-- verify:{tier} --> block")
    text = pattern.sub(lambda m: m.group(1) + body + m.group(2), text)
doc.write_text(text)
