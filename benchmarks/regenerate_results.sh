#!/usr/bin/env bash
# Every run behind the numbers in README.md and docs/results.md, in order (about 40 min on this
# 2-core machine, without the demo videos and the tuning: docs/tuning.md has the tune commands;
# the pictures README.md and docs/ show: make pictures).
# Usage: bash benchmarks/regenerate_results.sh [OUT [PART]]  (default out/; PART "a", "b" or "c"
# runs one of its independent parts, so that two cores can share the work; "c": the
# position-only forms and the acceptance checks)
set -euo pipefail
cd "$(dirname "$0")/.."
R=.venv/bin/rnmujoco
O=${1:-out}
PART=${2:-abc}
EX=examples/sliding_mode.py:SlidingMode,examples/pressure_feedback.py:PressureFeedback
EX=$EX,examples/two_cylinder.py:CrossCoupled,examples/ladrc.py:LADRC
if [[ $PART == *a* ]]; then
# the tuned built-ins (engineered forms, the defaults) and the plug-in examples, every case,
# with each controller's margins at the arc's middle pose in report.md
$R compare --case all --controllers "all,$EX" --out "$O/compare-all"
# the arc at 0 / 500 / 1000 kg on the nominal plant, the soft plant and the drill-floor preset
for plant in nominal soft drill-floor; do
  case $plant in
    nominal) P=() ;;
    soft) P=(--params params/soft-plant.toml) ;;
    drill-floor) P=(--params params/drill-floor.toml) ;;
  esac
  $R sweep --controllers "all,$EX" --case arc --load-kg 0,500,1000 "${P[@]}" --no-plots \
      --out "$O/sweep-$plant"
done
$R compare --case all --params params/drill-floor.toml --no-plots --out "$O/compare-drill-floor"
fi
if [[ $PART == *b* ]]; then
# the published forms (the paper's third-order ADRC pair, PIDs without feed-forward)
$R compare --case all --params params/as-published.toml --no-plots --out "$O/compare-published"
# stability margins of the four built-ins: 3 poses x 3 loads, nominal plant
$R margins --controllers all --out "$O/margins"
# ... held and moving at the plan's speed (linear model and identified while moving) a quarter and
# half way out, half way back
$R margins --controllers all --moving --no-plots --out "$O/margins-moving"
# ... and two plug-in examples: the pressure feedback (the classic damping of a hydraulic mode)
# and the second ADRC design
$R margins --controllers examples/pressure_feedback.py:PressureFeedback,examples/ladrc.py:LADRC \
    --no-plots --out "$O/margins-plugins"
# paper mode (the published forms, the paper's plant) and its calibration's evaluation
$R compare --case square --params params/paper.toml --no-plots --out "$O/compare-paper"
$R calibrate --params params/paper.toml --no-fit --out "$O/calibrate-paper"
$R plan --round-trip --out "$O/plan"
fi
if [[ $PART == *c* ]]; then
# the position-only engineered forms (no load-pressure feedback), tuned alike
$R compare --case all --params params/position-only.toml --no-plots --out "$O/compare-position-only"
$R margins --controllers all --params params/position-only.toml --no-plots --out "$O/margins-position-only"
# the acceptance figures: linear Ms and damping, hold, hunting, arc, valve-gain error
.venv/bin/python benchmarks/comparison_checks.py | tee "$O/comparison-checks.txt"
.venv/bin/python benchmarks/comparison_checks.py --params params/position-only.toml \
    | tee "$O/comparison-checks-position-only.txt"
fi
.venv/bin/python benchmarks/results_tables.py "$O" | tee "$O/results-tables.md"
