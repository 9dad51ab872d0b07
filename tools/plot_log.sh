#!/usr/bin/env bash
# plot_log.sh BIN LOG PNG — trajectories (x-y) and position error over time of a log's
# estimate channels against GROUND_TRUTH, with gnuplot.
set -euo pipefail
BIN="$1" LOG="$2" PNG="$3"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
"$BIN/tandem_eval" --csv "$tmp" "$LOG" >/dev/null
series() {  # file title style
  [ -s "$tmp/$1.csv" ] && printf '"%s" using %s title "%s" %s, ' "$tmp/$1.csv" "$4" "$2" "$3"
  return 0
}
traj="$(series GROUND_TRUTH 'ground truth' 'with lines lw 3 lc rgb "#d62728"' '2:3')"
traj+="$(series WHEEL_ODOMETRY 'wheel encoder' 'with lines dt 2 lw 2 lc rgb "#1f77b4"' '2:3')"
traj+="$(series ULTRASONIC 'ultrasonic' 'with points pt 7 ps 0.5 lc rgb "#2ca02c"' '2:3')"
traj+="$(series EKF_STATE 'EKF' 'with lines lw 1.5 lc rgb "#9467bd"' '2:3')"
traj+="$(series MARKER_DETECTION 'vision' 'with points pt 6 ps 0.4 lc rgb "#ff7f0e"' '2:3')"
err="$(series WHEEL_ODOMETRY 'wheel encoder' 'with lines dt 2 lw 2 lc rgb "#1f77b4"' '1:6')"
err+="$(series ULTRASONIC 'ultrasonic' 'with points pt 7 ps 0.5 lc rgb "#2ca02c"' '1:6')"
err+="$(series EKF_STATE 'EKF' 'with lines lw 1.5 lc rgb "#9467bd"' '1:6')"
err+="$(series MARKER_DETECTION 'vision' 'with points pt 6 ps 0.4 lc rgb "#ff7f0e"' '1:6')"
gnuplot <<GP
set terminal pngcairo size 1400,650 font "DejaVu Sans,11"
set output "$PNG"
set datafile separator ","
set key autotitle columnhead
set multiplot layout 1,2 title "tandem: $(basename "$LOG")"
set title "trajectory in U (table 1.6 m x 1.6 m)"
set xlabel "x [m]"; set ylabel "y [m]"
set size ratio -1
set xrange [0:1.6]; set yrange [-1.6:0]
set grid
set key bottom right
plot ${traj%, }
set size noratio
set title "position error against ground truth"
set xlabel "t [s]"; set ylabel "error [m]"
set autoscale
set yrange [0:0.12]
set key top left
plot ${err%, }
unset multiplot
GP
