#!/bin/sh
# The main job: the paper's straight-line test as a fleet of processes over Zenoh in lockstep (world,
# virtual leaders, the follower, supervisor, recorder), its recording and figures under runs/, then
# the paper's analyses for its boat. BIN is the folder of the installed `swarm`; RUNS the output root.
set -eu
BIN=${BIN:-.venv/bin}
RUNS=${RUNS:-runs}
OUT="$RUNS/paper-straight"
mkdir -p "$RUNS"
swarm() { "$BIN/swarm" "$@"; }

echo "== paper-straight: processes over Zenoh, lockstep clock =="
swarm sim run paper-straight --engine processes --clock lockstep --out "$OUT"
echo
echo "== report from the recording =="
swarm report "$OUT/run.mcap" -o "$OUT/report"
echo
echo "== F1 from the simulation (the world's true states) and from the report of its recording =="
"$BIN/python" - "$OUT/metrics.json" "$OUT/report/metrics.json" <<'PY'
import json, sys
sim, rep = (json.load(open(path, encoding="utf-8"))["followers"]["F1"] for path in sys.argv[1:3])
print(f"{'F1':<16}{'simulation':>12}{'report':>12}{'difference':>12}")
for key, label in (("rms_error_m", "rms [m]"), ("max_error_m", "max [m]"), ("error_end_m", "end [m]"),
                   ("converged_s", "converged [s]"), ("lateral_drift_m", "drift [m]")):
    a, b = sim[key], rep[key]
    diff = "-" if a is None or b is None else f"{abs(a - b):.4f}"
    print(f"{label:<16}{'-' if a is None else f'{a:.4f}':>12}{'-' if b is None else f'{b:.4f}':>12}{diff:>12}")
PY
echo
mkdir -p "$RUNS/analysis"
echo "== Fig. 5 and 6 with the paper's printed coefficients; the same with the model's =="
swarm analyze zero-dynamics --coefficients paper --speed 0.5 --kappa-range 0:20 --plot "$RUNS/analysis/fig5_paper.png"
swarm analyze zero-dynamics --coefficients paper --kappa 9.5 --speed-range 0:20 --plot "$RUNS/analysis/fig6_paper.png"
swarm analyze zero-dynamics --coefficients model --speed 0.5 --kappa-range 0:20 --plot "$RUNS/analysis/fig5_model.png"
swarm analyze zero-dynamics --coefficients model --kappa 9.5 --speed-range 0:20 --plot "$RUNS/analysis/fig6_model.png"
echo
echo "== Heading offset on the paper's circle; disturbances of the three tests (eq 50-53) =="
swarm analyze heading-offset --speed 0.5 --kappa 9.5 --radius 6.75
swarm analyze disturbance --rpm 5400 --rudder-deg 6 --sway-mps 0.2
swarm analyze disturbance --rpm 5800 --rudder-deg 8 --sway-mps 0.4
swarm analyze disturbance --rpm 5250 --rudder-deg 3 --sway-mps 0.05
swarm analyze singularity
echo
echo "recording, world series and figures in $OUT; analysis figures in $RUNS/analysis"
