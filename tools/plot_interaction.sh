#!/usr/bin/env bash
# plot_interaction.sh DIR PNG — the paper's Figs. 2-3 from `tandem_interaction DIR`'s CSVs: the
# point and the two-link arm's end-effector in the plane, d_rel and the interaction mode in time.
set -euo pipefail
DIR="${1:?usage: plot_interaction.sh DIR PNG}" PNG="${2:?usage: plot_interaction.sh DIR PNG}"
for f in vertical horizontal; do [ -s "$DIR/$f.csv" ] || { echo "plot_interaction: no $DIR/$f.csv" >&2; exit 1; }; done
out_dir="$(dirname "$PNG")"
[ -d "$out_dir" ] || { echo "plot_interaction: no folder $out_dir" >&2; exit 1; }
gnuplot <<GP
set terminal pngcairo size 1400,1000 font "DejaVu Sans,11"
set output "$PNG"
set datafile separator ","
set multiplot layout 2,2 title "interaction mode past the two-link arm (Sect. 3.1, Figs. 2-3): OUT\\\\_OF\\\\_SCOPE 0, APPROACH 1, STOP 2, WITHDRAW 4"
set grid
set size ratio -1
set xrange [-1.6:1.6]; set yrange [-1.6:1.6]
set xlabel "x [m]"; set ylabel "y [m]"
set object 1 circle at 0,0 size 1.0 fc rgb "#888888" fs empty dt 2
set object 2 circle at 0,0 size 0.1 fc rgb "black" fs solid
do for [run in "vertical horizontal"] {
  set title sprintf("%s pass: paths (dashed circle: the scope, 1.0 m)", run)
  plot sprintf("$DIR/%s.csv", run) using 2:3 every ::1 with lines lw 3 lc rgb "#d62728" title "moving point (robot)", \
       "" using 4:5 every ::1 with lines lw 2 lc rgb "#1f77b4" title "end-effector"
}
unset object 1; unset object 2
set size noratio
set autoscale
set xlabel "t [s]"; set ylabel "d_{rel} [m]"
set y2label "mode"; set y2range [-0.5:5.5]; set y2tics 0,1,5; set ytics nomirror
set key top right
do for [run in "vertical horizontal"] {
  set title sprintf("%s pass: d_{rel} (eq. 1) and the mode", run)
  plot sprintf("$DIR/%s.csv", run) using 1:7 every ::1 with lines lw 2 lc rgb "#2ca02c" title "d_{rel}", \
       "" using 1:6 every ::1 axes x1y2 with steps lw 2 lc rgb "#9467bd" title "mode", \
       "" using 1:(\$8*0.1) every ::1 with lines dt 2 lc rgb "black" title "stop commanded (0.1 = yes)"
}
unset multiplot
GP
