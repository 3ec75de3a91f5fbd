#!/bin/bash
# Screenshots of the HTML reports, as a reader's browser shows them (headless Chromium):
# a run with three planners and two replayed trials, and a two-field sweep.
#
#   scripts/screenshot_reports.sh [OUT]   (default OUT: assets/figures; needs chromium)
#
# Writes OUT/report_run.png and OUT/report_sweep.png (the top 2,400 px of each page).
set -euo pipefail
out=${1:-assets/figures}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
graspeval run --objects tube --poses 1 --reps 2 --methods denoun,suzuki,examples.antipodal:plan \
  --out "$work/run" >/dev/null
graspeval show "$work/run" --trial 0 --method denoun --format gif --fps 2 >/dev/null
graspeval show "$work/run" --trial 0 --method examples.antipodal:plan --format gif --fps 2 \
  >/dev/null
graspeval sweep --objects tube,duct_tape --poses 1 --reps 2 --grid h=0.2,0.3 \
  --grid crop_z_max=0.3,0.5 --out "$work/sweep" >/dev/null
for name in run sweep; do
  graspeval report "$work/$name" >/dev/null
  chromium --headless=new --no-sandbox --disable-gpu --hide-scrollbars --window-size=1100,2400 \
    --screenshot="$out/report_$name.png" "file://$work/$name/report.html" >/dev/null 2>&1
  echo "wrote $out/report_$name.png"
done
