#!/usr/bin/env bash
# startup_libraries_check.sh BUILD_DIR PROGRAM... — the programs (every installed one: ctest
# passes cmake/Install.cmake's list) start without OpenCV's videoio and imgcodecs: Debian's builds
# of those pull in GStreamer, FFmpeg and GDAL (~240 libraries, 0.1-0.2 s at every start), so the
# camera loads them from tandem_media.so only when a video or a JPEG is first needed
# (services/camera/media.hpp). tandem_calibrate and tandem_detect read image files and link
# them; any other program that links either again fails here.
set -uo pipefail
BIN="$1/bin"
shift
failures=0
[ $# -gt 0 ] || { echo "FAIL: no programs given"; exit 1; }
[ -f "$BIN/tandem_media.so" ] || { echo "FAIL: $BIN/tandem_media.so not built"; failures=$((failures + 1)); }
for p in "$@"; do
  if [ ! -x "$BIN/$p" ]; then
    echo "FAIL: $BIN/$p missing"
    failures=$((failures + 1))
    continue
  fi
  libs="$(ldd "$BIN/$p")"
  heavy="$(grep -oE 'libopencv_(videoio|imgcodecs)[^ ]*' <<<"$libs" | sort -u | tr '\n' ' ')"
  case "$p" in
    tandem_calibrate | tandem_detect) verdict="${heavy:+(reads image files: links $heavy)}" ;;
    *)
      verdict="${heavy:+FAIL: loads $heavy}"
      [ -z "$heavy" ] || failures=$((failures + 1))
      ;;
  esac
  printf '%-26s %3d libraries %s\n' "$p" "$(wc -l <<<"$libs")" "$verdict"
done
if [ "$failures" -eq 0 ]; then echo "startup libraries: ok ($# programs)"; else echo "startup libraries: $failures failures"; fi
[ "$failures" -eq 0 ]
