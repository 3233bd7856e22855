#!/bin/sh
# The main job for now: the paper's analyses for its boat, as tables, with root-locus plots.
# BIN is the folder of the installed `swarm` command; RUNS is where the figures go.
set -eu
BIN=${BIN:-.venv/bin}
OUT=${RUNS:-runs}/analysis
mkdir -p "$OUT"
swarm() { "$BIN/swarm" "$@"; }

echo "== Fig. 5: kappa sweep at 0.5 m/s, the paper's printed coefficients =="
swarm analyze zero-dynamics --coefficients paper --speed 0.5 --kappa-range 0:20 --plot "$OUT/fig5_paper.png"
echo
echo "== Fig. 6: speed sweep at kappa 9.5, the paper's printed coefficients =="
swarm analyze zero-dynamics --coefficients paper --kappa 9.5 --speed-range 0:20 --plot "$OUT/fig6_paper.png"
echo
echo "== The same sweeps with coefficients derived from the model =="
swarm analyze zero-dynamics --coefficients model --speed 0.5 --kappa-range 0:20 --plot "$OUT/fig5_model.png"
echo
swarm analyze zero-dynamics --coefficients model --kappa 9.5 --speed-range 0:20 --plot "$OUT/fig6_model.png"
echo
echo "== Heading offset on the paper's circle =="
swarm analyze heading-offset --speed 0.5 --kappa 9.5 --radius 6.75
echo
echo "== Disturbances of the three field tests (eq 50-53) =="
swarm analyze disturbance --rpm 5400 --rudder-deg 6 --sway-mps 0.2
swarm analyze disturbance --rpm 5800 --rudder-deg 8 --sway-mps 0.4
swarm analyze disturbance --rpm 5250 --rudder-deg 3 --sway-mps 0.05
echo
swarm analyze singularity
echo
echo "figures written to $OUT"
