#!/usr/bin/env bash
# plot_log.sh BIN LOG PNG — trajectories (x-y) and position error over time of a log's
# estimate channels against GROUND_TRUTH, with gnuplot; with ROBOT_POSITION also the switched
# position and, in a strip under the errors, its active source (VISION / EKF / NONE).
set -euo pipefail
BIN="$1" LOG="$2" PNG="$3"
out_dir="$(dirname -- "$PNG")"
[ -d "$out_dir" ] || { echo "tandem plot: no folder '$out_dir' for $PNG" >&2; exit 1; }
if [ -e "$PNG" ] && [ "$(realpath -- "$PNG")" = "$(realpath -- "$LOG")" ]; then
  echo "tandem plot: $PNG is the log itself; not overwritten" >&2; exit 1
fi
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
"$BIN/tandem_eval" --csv "$tmp" "$LOG" >/dev/null
series() {  # file title style using
  [ -s "$tmp/$1.csv" ] && printf '"%s" using %s title "%s" %s, ' "$tmp/$1.csv" "$4" "$2" "$3"
  return 0
}
csvs() { for f in "$@"; do [ -s "$tmp/$f.csv" ] && printf '%s\n' "$tmp/$f.csv"; done; echo /dev/null; }
estimates=(WHEEL_ODOMETRY ULTRASONIC EKF_STATE MARKER_DETECTION ROBOT_POSITION)
# Errors span mm (vision) to dm (wheel encoder): a log axis over the decades the data covers,
# its floor the decade under half the smallest error but not under 10 µm. Smaller values and exact
# zeros (which a log axis cannot show) sit on the floor, labelled "≤".
read -r elo ehi < <(csvs "${estimates[@]}" | xargs awk -F, '
  function fl(x) { return x == int(x) ? x : (x > 0 ? int(x) : int(x) - 1) }
  FNR > 1 && $6 != "nan" && $6 != "-nan" && $6 + 0 > 0 {
    e = $6 + 0; if (n++ == 0 || e < lo) lo = e; if (e > hi) hi = e }
  END { if (!n) { print "none none"; exit }
        a = 10 ^ fl(log(lo / 2) / log(10)); if (a < 1e-5) a = 1e-5
        b = 10 ^ -fl(-log(hi) / log(10)); print a, (b > a ? b : 10 * a) }')
read -r t0 t1 < <(csvs GROUND_TRUTH "${estimates[@]}" | xargs awk -F, '
  FNR > 1 { t = $1 + 0; if (n++ == 0 || t < lo) lo = t; if (t > hi) hi = t }
  END { if (!n || hi <= lo) { lo = 0; hi = 1 } print lo, hi }')
rp_csv="$tmp/ROBOT_POSITION.csv"
have_rp=0
[ -s "$rp_csv" ] && [ "$(wc -l < "$rp_csv")" -gt 2 ] && have_rp=1
rp_style='noenhanced with lines lw 1.2 lc rgb "#000000"'
traj="$(series GROUND_TRUTH 'ground truth' 'with lines lw 3 lc rgb "#d62728"' '2:3')"
traj+="$(series WHEEL_ODOMETRY 'wheel encoder' 'with lines dt 2 lw 2 lc rgb "#1f77b4"' '2:3')"
traj+="$(series ULTRASONIC 'ultrasonic' 'with points pt 7 ps 0.5 lc rgb "#2ca02c"' '2:3')"
traj+="$(series EKF_STATE 'EKF' 'with lines lw 1.5 lc rgb "#9467bd"' '2:3')"
traj+="$(series MARKER_DETECTION 'vision' 'with points pt 6 ps 0.4 lc rgb "#ff7f0e"' '2:3')"
traj+="$(series ROBOT_POSITION 'ROBOT_POSITION' "$rp_style" '2:3')"
traj+="$(series ARM_STATE 'end-effector' 'with lines lw 1.5 lc rgb "#e6b800"' '2:3')"
err="$(series WHEEL_ODOMETRY 'wheel encoder' 'with lines dt 2 lw 2 lc rgb "#1f77b4"' '1:(on_axis(column(6)))')"
err+="$(series ULTRASONIC 'ultrasonic' 'with points pt 7 ps 0.5 lc rgb "#2ca02c"' '1:(on_axis(column(6)))')"
err+="$(series EKF_STATE 'EKF' 'with lines lw 1.5 lc rgb "#9467bd"' '1:(on_axis(column(6)))')"
err+="$(series MARKER_DETECTION 'vision' 'with points pt 6 ps 0.4 lc rgb "#ff7f0e"' '1:(on_axis(column(6)))')"
err+="$(series ROBOT_POSITION 'ROBOT_POSITION' "$rp_style" '1:(on_axis(column(6)))')"
if [ "$elo" = none ]; then  # no GROUND_TRUTH: an empty panel that says so
  err_axis='set yrange [0:1]; unset ytics
    set label 1 "no GROUND_TRUTH in this log: no errors" at graph 0.5,0.5 center noenhanced'
  err="NaN notitle, "
  elo=0
else
  err_axis="set yrange [$elo:$ehi]; set logscale y; set format y '%g'; set ytics add ('≤$elo' $elo)"
fi
have_mode=0
[ -s "$tmp/INTERACTION.csv" ] && have_mode=1
if [ "$have_rp" = 1 ]; then
  # the source strip shares the error panel's time axis, which loses its own labels
  err_bottom=0.31 err_right=0.90 err_xaxis='unset xlabel; set format x ""'
  src_bottom=0.10
  [ "$have_mode" = 1 ] && src_bottom=0.20
  # one box per sample, as wide as the median spacing, so gaps in the messages show as gaps
  box_w="$(awk -F, 'FNR > 2 { print $1 - p } FNR > 1 { p = $1 }' "$rp_csv" | sort -g | awk '{ d[NR] = $1 }
    END { print d[int((NR + 1) / 2)] * 1.05 }')"
  band() { printf '"%s" using 1:(column(7) == %s ? 1 : NaN) with boxes lc rgb "%s" title "%s", ' "$rp_csv" "$@"; }
  bands="$(band 1 '#ff7f0e' VISION)$(band 2 '#9467bd' EKF)$(band 0 '#7f7f7f' NONE)"
else
  err_bottom=0.10 err_right=0.98 err_xaxis='set xlabel "t [s]"' box_w=0 bands="" src_bottom=0.10
fi
if [ "$have_mode" = 1 ] && [ "$have_rp" = 0 ]; then err_bottom=0.22 err_xaxis='unset xlabel; set format x ""'; fi
gnuplot <<GP
set terminal pngcairo size 1500,720 font "DejaVu Sans,11"
set encoding utf8
set output "$tmp/plot.png"
set datafile separator ","
set key autotitle columnhead
on_axis(e) = e < $elo ? $elo : e
set multiplot title "tandem: $(basename "$LOG")" noenhanced
set lmargin at screen 0.05; set rmargin at screen 0.45; set tmargin at screen 0.90; set bmargin at screen 0.10
set title "trajectory in U (table 1.6 m x 1.6 m)"
set xlabel "x [m]"; set ylabel "y [m]"
set size ratio -1
set xrange [0:1.6]; set yrange [-1.6:0]
set grid
set key bottom right
plot ${traj%, }
set size noratio
set lmargin at screen 0.53; set rmargin at screen $err_right
set tmargin at screen 0.90; set bmargin at screen $err_bottom
set title "position error against ground truth"
set ylabel "error [m]"
$err_xaxis
set xrange [$t0:$t1]
$err_axis
set key top left horizontal maxcols 3 opaque
plot ${err%, }
if ($have_rp) {
  unset logscale y; unset label 1
  set tmargin at screen 0.28; set bmargin at screen $src_bottom
  unset title; set ylabel "source"
  if ($have_mode) { unset xlabel; set format x "" } else { set xlabel "t [s]"; set format x "%g" }
  set yrange [0:1]; unset ytics
  set grid noytics
  set style fill solid 0.85 noborder
  set boxwidth $box_w absolute
  set key outside right center vertical noopaque
  plot ${bands%, }
}
if ($have_mode) {
  # the interaction mode (Sect. 3.1) on the same time axis
  unset logscale y; unset label 1
  set tmargin at screen 0.18; set bmargin at screen 0.06
  unset title; set ylabel "mode" offset 1
  set xlabel "t [s]" offset 0,0.6; set format x "%g"
  set yrange [-0.5:5.5]
  set ytics ("OUT" 0, "APPR" 1, "STOP" 2, "FAIL" 3, "WDRAW" 4, "FEED" 5) font ",8"
  set key outside right center vertical noopaque
  plot "$tmp/INTERACTION.csv" using 1:2 with steps lw 2 lc rgb "#2ca02c" notitle
}
unset multiplot
GP
# the picture appears whole or not at all
mv -f "$tmp/plot.png" "$PNG"
