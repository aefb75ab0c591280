#!/usr/bin/env bash
# The README's `weldforce compute` examples, in order (no service needed). The README shows this
# file verbatim and tests/readme_examples.rs runs it. Needs `weldforce` on PATH.
set -euo pipefail
cd "$(dirname "$0")/.." # the example files are named from the repository's root

echo '## one weld from a CSV file (x_mm,z_mm), five speeds, as a table'
weldforce compute --input examples/weld.csv --speeds-kmh 40,80,140,200,300

echo '## the same weld as one JSON object'
weldforce compute --input examples/weld.csv --speeds-kmh 40,80,140,200,300 --format json

echo '## a RAILPROF export (x vert hor) on 60E1 rail at 300 km/h'
weldforce compute --input examples/weld-railprof.txt --rail 60E1 --speeds-kmh 300

echo '## a weld of the Table 2 population at 300 km/h: the linear contact law, then auto (Hertz)'
weldforce compute --input examples/weld-contact-loss.csv --rail 60E1 --speeds-kmh 300 --contact linear
weldforce compute --input examples/weld-contact-loss.csv --rail 60E1 --speeds-kmh 300
