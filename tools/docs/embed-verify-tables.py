#!/usr/bin/env python3
"""Copies the generated verify tables (docs/verify/TIER.md, the output of
`poresph verify [--full] --markdown`) into docs/verification.md between its
<!-- verify:TIER --> markers. tests/suite/docs.rs fails when they differ."""
import pathlib, re, sys

root = pathlib.Path(__file__).resolve().parents[2]
doc = root / "docs/verification.md"
text = doc.read_text()
for tier in ("quick", "full"):
    src = root / f"docs/verify/{tier}.md"
    if not src.exists():
        continue
    body = src.read_text()
    pattern = re.compile(rf"(<!-- verify:{tier} -->\n).*?(<!-- /verify:{tier} -->)", re.S)
    if not pattern.search(text):
        sys.exit(f"docs/verification.md has no <!-- verify:{tier} --> block")
    text = pattern.sub(lambda m: m.group(1) + body + m.group(2), text)
doc.write_text(text)
