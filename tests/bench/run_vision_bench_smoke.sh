#!/usr/bin/env bash
# ctest vision_benchmarks_run: every vision and render benchmark runs briefly and takes the path
# it is named for (each reports an error otherwise). No time is checked.
set -euo pipefail
bench="$1"
out="$("$bench" --benchmark_filter='DetectMarkers|AprilTag|Service_|Render' --benchmark_min_time=0.01 2>&1)"
echo "$out"
if grep -q "ERROR OCCURRED" <<<"$out"; then echo "vision_benchmarks_run: a benchmark reported an error" >&2; exit 1; fi
for name in BM_Baseline_DetectMarkers BM_Service_Cold_FullResolution BM_Service_Cold_Decimated BM_Service_RoiTracked \
  BM_Baseline_RenderFullFrame BM_Render_MovingCamera BM_Render_FixedCamera ${TANDEM_EXPECT_APRILTAG:+BM_Peer_AprilTag3}; do
  grep -q "^$name/" <<<"$out" || { echo "vision_benchmarks_run: $name did not run" >&2; exit 1; }
done
