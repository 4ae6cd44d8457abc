#!/bin/sh
# Issue #8 plots (docs/img/sailing_*.png) and the trade-off table (stdout), from the
# workspace root: runs the sailing scenarios in-process (launcher/examples/sailing_plots.rs).
set -e
cd "$(dirname "$0")/.."
cargo run --release -q -p launcher --example sailing_plots -- "${1:-docs/img}"
