#!/usr/bin/env bash
# startup_libraries_check.sh BUILD_DIR — the programs that host nodes or read logs start without
# OpenCV's videoio and imgcodecs: Debian's builds of those pull in GStreamer, FFmpeg and GDAL
# (~240 libraries, ~0.1 s at every start), so the camera loads them from tandem_media.so only
# when a video or a JPEG is first needed (services/camera/media.hpp). Linking either again, by a
# new use of cv::imread or cv::VideoCapture in the services or tools' shared code, fails here.
set -uo pipefail
BIN="$1/bin"
failures=0
[ -f "$BIN/tandem_media.so" ] || { echo "FAIL: $BIN/tandem_media.so not built"; failures=$((failures + 1)); }
for p in tandem_replay tandem_sim tandem_config tandem_report tandem_regress tandem_experiment tandem_eval \
  tandem_info tandem_camera tandem_vision tandem_ekf tandem_switcher tandem_arm_control; do
  if [ ! -x "$BIN/$p" ]; then
    echo "FAIL: $BIN/$p missing"
    failures=$((failures + 1))
    continue
  fi
  libs="$(ldd "$BIN/$p")"
  heavy="$(grep -oE 'libopencv_(videoio|imgcodecs)[^ ]*' <<<"$libs" | sort -u | tr '\n' ' ')"
  printf '%-20s %3d libraries %s\n' "$p" "$(wc -l <<<"$libs")" "${heavy:+FAIL: loads $heavy}"
  [ -z "$heavy" ] || failures=$((failures + 1))
done
if [ "$failures" -eq 0 ]; then echo "startup libraries: ok"; else echo "startup libraries: $failures failures"; fi
[ "$failures" -eq 0 ]
