#!/usr/bin/env bash
# Redraws every chart of docs/gallery from the sample recordings, two short runs and a cell-problem
# Pe sweep (about 30 s):
#   bash docs/gallery/regenerate.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
cargo build --release --quiet
p=target/release/poresph
g=docs/gallery
tmp=$(mktemp -d)
for a in flow tortuosity seepage dispersion; do
  $p analyze $a recordings/sample-convection-square.mcap --plot $g/tracers-$a.svg > /dev/null
done
$p analyze diffusivity recordings/sample-diffusivity-square.mcap --plot $g/diffusivity.svg > /dev/null
# a plume (slab source, section 5.7 at coarse resolution) and a flow driven at 30 degrees
$p run dispersion-square --set resolution.across=20 --set transport.cells=[5,1] --set transport.source_cell=[2,0] \
  --set transport.duration=4 --out $tmp/plume.mcap --json > /dev/null
$p analyze dispersion $tmp/plume.mcap --plot $g/plume-dispersion.svg > /dev/null
$p run dispersion-square --set resolution.across=20 --set drive.angle_deg=30 --set transport.problem=disk \
  --set transport.radius=4e-4 --set transport.cells=[7,5] --set transport.source_cell=[2,1] \
  --set 'transport.source_offset=[9.9e-4,9.9e-4]' --set transport.duration=6 --out $tmp/angled.mcap --json > /dev/null
$p analyze flow $tmp/angled.mcap --plot $g/flow-at-30-degrees.svg > /dev/null
$p analyze flow $tmp/angled.mcap --plot $g/flow-at-30-degrees-slide.png --size 1600x900 --font-scale 1.6 > /dev/null
# the long-time dispersion of the section 5.7 cell against Pe (cell problem, 30 across)
$p study dispersion-pe --set resolution.across=30 --points 12 --out $tmp/pe > /dev/null
cp $tmp/pe/dispersion-pe-dispersion-tensor-square.svg $g/dispersion-pe.svg
rm -rf "$tmp"
echo "charts written to $g"
