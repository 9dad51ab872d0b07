#!/usr/bin/env bash
# run_fuzzers.sh BUILD_DIR SECONDS [TARGET...] — builds the libFuzzer targets with clang (address and
# undefined sanitizers) into BUILD_DIR/fuzz and runs each for SECONDS, seeded from the committed
# log and profile and Marvelmind frames of every decoded code (the issue's test vector among them).
# TARGETs (decode, log_reader, config, marvelmind, ur_rtde, image) run only those, e.g. a long run of one:
#   tests/fuzz/run_fuzzers.sh build 400 marvelmind
# Exit non-zero on a finding. Prints the executions per target.
set -euo pipefail
BUILD="$(cd "$1" && pwd)" SECS="$2"
shift 2
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(decode log_reader config marvelmind ur_rtde image)
ROOT="$(cd "$(dirname "$0")/../.." && pwd)"
CXX="$(command -v clang++-14 || command -v clang++ || true)"
[ -n "$CXX" ] || { echo "run_fuzzers: clang++ not found (Debian: clang-14)"; exit 1; }
OUT="$BUILD/fuzz"
mkdir -p "$OUT"
flags=(-std=c++17 -O1 -g -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all -fno-strict-aliasing
  -I"$ROOT/common/include" -I"$ROOT/services" -I"$BUILD/lcmtypes/cpp" -I/usr/include/eigen3 $(pkg-config --cflags lcm))
build() {  # name sources... [-- more compiler and linker arguments] (links lcm and yaml-cpp)
  local name="$1"; shift
  local sources=() extra=() s
  while [ $# -gt 0 ] && [ "$1" != -- ]; do sources+=("$1"); shift; done
  [ $# -gt 0 ] && shift && extra=("$@")
  local deps=("${sources[@]}" "$ROOT/common/include")
  for s in "${sources[@]}"; do [ -f "${s%.cpp}.hpp" ] && deps+=("${s%.cpp}.hpp"); done  # a source's own header
  if [ ! -x "$OUT/$name" ] || [ -n "$(find "${deps[@]}" -newer "$OUT/$name" -print -quit)" ]; then
    "$CXX" "${flags[@]}" "${sources[@]}" -o "$OUT/$name" "${extra[@]}" $(pkg-config --libs lcm) -lyaml-cpp
  fi
}
build fuzz_decode "$ROOT/tests/fuzz/fuzz_decode.cpp"
build fuzz_log_reader "$ROOT/tests/fuzz/fuzz_log_reader.cpp" "$ROOT/common/src/log_io.cpp"
build fuzz_config "$ROOT/tests/fuzz/fuzz_config.cpp" "$ROOT/common/src/config.cpp"
build fuzz_marvelmind "$ROOT/tests/fuzz/fuzz_marvelmind.cpp" "$ROOT/services/ultrasonic/marvelmind_parser.cpp" \
  "$ROOT/services/ultrasonic/marvelmind_source.cpp"
build fuzz_ur_rtde "$ROOT/tests/fuzz/fuzz_ur_rtde.cpp" "$ROOT/services/arm/ur_rtde_protocol.cpp" \
  "$ROOT/services/arm/ur_rtde_client.cpp"
build fuzz_image "$ROOT/tests/fuzz/fuzz_image.cpp" "$ROOT/services/camera/image_codec.cpp" \
  "$ROOT/services/camera/media.cpp" -- $(pkg-config --cflags opencv4) -lopencv_core -lopencv_imgproc -ldl
# JPEG through OpenCV's decoder: the build's video and image module (not sanitized itself)
export TANDEM_MEDIA_MODULE="$BUILD/bin/tandem_media.so"
[ -f "$TANDEM_MEDIA_MODULE" ] || { echo "run_fuzzers: $TANDEM_MEDIA_MODULE missing (build the project first)"; exit 1; }

# seeds: a few events of the live log (each message as a decode input), the log's head, the profile
seeds="$OUT/seeds"
rm -rf "$seeds" && mkdir -p "$seeds/decode" "$seeds/log" "$seeds/config" "$seeds/marvelmind" "$seeds/ur_rtde" "$seeds/image"
head -c 20000 "$ROOT/logs/dynamic_live.lcm" >"$seeds/log/head.lcm"
cp "$ROOT/deploy/profiles/sim.yaml" "$seeds/config/"
# the issue's 0x0011 test vector (after the fuzzer's chunking byte), alone and twice with noise
vector='\xff\x47\x11\x00\x16\xe8\x03\x00\x00\xd2\x04\x00\x00\xc9\xfd\xff\xff\x64\x00\x00\x00\x02\x07\x00\x00\x00\x00\x3e\xc4'
printf "\x07$vector" >"$seeds/marvelmind/vector"
printf "\x2a\x01\xff\x47$vector\x00\xff$vector\xff\x47\x11" >"$seeds/marvelmind/noisy"
# RTDE: a whole handshake's answers from the controller (phase 0), a data package stream (phase 5)
rtde_hs='\x00\x04\x56\x01\x00\x13\x76\x00\x00\x00\x05\x00\x00\x00\x0c\x00\x00\x00\x02\x00\x00\x00\x00'
printf "\x03$rtde_hs\x00\x04\x53\x01" >"$seeds/ur_rtde/handshake"
python3 - "$seeds/ur_rtde/data" <<'PY'
import struct, sys
pkt = struct.pack('>Bd', 1, 50.0) + struct.pack('>18d', *[0.1 * i for i in range(18)]) + struct.pack('>I', 2)
pkt = struct.pack('>HB', len(pkt) + 3, 0x55) + pkt
msg = b'\x05hello\x04fake\x03'
open(sys.argv[1], 'wb').write(b'\x57' + pkt + struct.pack('>HB', len(msg) + 3, 0x4d) + msg + pkt)
PY
# a frame of each other decoded code (positions in cm and with a 64-bit stamp, raw and fused IMU), so
# the fuzzer starts inside every decoder instead of having to find a CRC for it
python3 - "$seeds/marvelmind" <<'PY'
import struct, sys
def crc(b):
    c = 0xFFFF
    for x in b:
        c ^= x
        for _ in range(8):
            c = (c >> 1) ^ 0xA001 if c & 1 else c >> 1
    return c
def frame(code, payload):
    f = bytes([0xFF, 0x47]) + struct.pack('<HB', code, len(payload)) + payload
    return f + struct.pack('<H', crc(f))
frames = {
    'cm': frame(0x0001, struct.pack('<IhhhBBH2x', 640, -150, 275, 31, 0, 12, 900)),
    'mm64': frame(0x0081, struct.pack('<qiiiBBH2x', 1765792800123, 4000, -2500, 180, 2, 3, 123)),
    'raw_imu': frame(0x0003, struct.pack('<9h6xI4x', 100, -200, 16384, 1, -2, 3, -300, 400, -500, 123456)),
    'fused_imu': frame(0x0005, struct.pack('<3i10h2xI4x', 1500, -250, 90, 7071, 0, 0, -7071, 120, -340, 5, 981, -20,
                                           9810, 654321)),
}
for name, f in frames.items():
    open(f'{sys.argv[1]}/{name}', 'wb').write(b'\x05' + f)
open(f'{sys.argv[1]}/all_codes', 'wb').write(b'\x11' + b''.join(frames.values()))
PY
# CAMERA_IMAGE: GRAY8 and RGB8 from fields (the odd first byte), and a simulated camera's JPEG
# frame as it comes off the bus (0.2 s simulated with camera.encoding=mjpeg)
python3 - "$seeds/image" <<'PY'
import struct, sys
def fields(fmt_index, w, h, stride, data):
    return bytes([1 | fmt_index << 1]) + struct.pack('<HHH', w, h, stride) + b'\x00' + data
open(f'{sys.argv[1]}/gray8', 'wb').write(fields(0, 8, 4, 8, bytes(range(32))))
open(f'{sys.argv[1]}/rgb8', 'wb').write(fields(1, 4, 2, 12, bytes(range(24))))
PY
if "$BUILD/bin/tandem_sim" --config "$ROOT/deploy/profiles/sim.yaml" --duration 0.2 --nodes sim_world,arm,camera \
  --set camera.encoding=mjpeg --out "$seeds/jpeg.lcm" >/dev/null 2>&1; then
  python3 - "$seeds/jpeg.lcm" "$seeds/image" <<'PY'
import struct, sys
data = open(sys.argv[1], 'rb').read()
pos = 0
while pos + 28 <= len(data):
    magic, num, ts, chlen, dlen = struct.unpack('>IqqII', data[pos:pos + 28])
    if data[pos + 28:pos + 28 + chlen] == b'CAMERA_IMAGE':
        msg = bytearray(data[pos + 28 + chlen:pos + 28 + chlen + dlen])
        open(f'{sys.argv[2]}/mjpeg', 'wb').write(b'\x00' + msg)
        # the same frame with its header and the message's width and height claiming 16000 x 16000
        # (hash 8, utime 8, then width and height; the header's size at FF C0 + 5)
        msg[16:24] = struct.pack('>ii', 16000, 16000)
        sof = msg.find(b'\xff\xc0', 44)
        if sof > 0:
            msg[sof + 5:sof + 9] = struct.pack('>HH', 16000, 16000)
            open(f'{sys.argv[2]}/mjpeg_huge', 'wb').write(b'\x00' + msg)
        break
    pos += 28 + chlen + dlen
PY
  rm -f "$seeds/jpeg.lcm"
fi
python3 - "$ROOT/logs/dynamic_live.lcm" "$seeds/decode" <<'PY'
import struct, sys
data = open(sys.argv[1], 'rb').read()
kinds = {'ARM_COMMAND': 0, 'ARM_STATE': 1, 'EKF_STATE': 2, 'CAMERA_IMAGE': 3, 'IMU': 4, 'INTERACTION': 5,
         'MARKER_DETECTION': 6, 'MOBILE_COMMAND': 7, 'GROUND_TRUTH': 8, 'ULTRASONIC': 9, 'ROBOT_POSITION': 10,
         'STATUS': 11, 'WHEEL_TICKS': 12, 'WHEEL_ODOMETRY': 8}
pos, seen = 0, {}
while pos + 28 <= len(data) and len(seen) < 40:
    magic, num, ts, chlen, dlen = struct.unpack('>IqqII', data[pos:pos + 28])
    ch = data[pos + 28:pos + 28 + chlen].decode()
    body = data[pos + 28 + chlen:pos + 28 + chlen + dlen]
    if ch in kinds and seen.get(ch, 0) < 3:
        seen[ch] = seen.get(ch, 0) + 1
        open(f'{sys.argv[2]}/{ch}_{seen[ch]}', 'wb').write(bytes([kinds[ch]]) + body)
    pos += 28 + chlen + dlen
PY

total=0
for t in "${targets[@]}"; do
  dir="$seeds/${t%_reader}"
  log="$OUT/fuzz_$t.log"
  # a fixed seed: the smoke run in ctest is the same every time (FUZZ_SEED=0 explores at random).
  # image: ASan's quarantine of freed frames (300 kB each) would hold 256 MB; 32 MB keeps its
  # peak well under the RSS limit (446 MB before, against 512)
  asan="${ASAN_OPTIONS:-}"
  [ "$t" != image ] || asan="quarantine_size_mb=32${asan:+:$asan}"
  if ! ASAN_OPTIONS="$asan" "$OUT/fuzz_$t" -seed="${FUZZ_SEED:-1}" -max_total_time="$SECS" -rss_limit_mb=512 -malloc_limit_mb=256 -print_final_stats=1 \
    -artifact_prefix="$OUT/crash_${t}_" "$dir" >"$log" 2>&1; then
    echo "run_fuzzers: fuzz_$t found a problem:"; tail -30 "$log"; exit 1
  fi
  n="$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)"
  echo "fuzz_$t: $n executions in ${SECS} s, no finding"
  total=$((total + n))
done
echo "fuzz: $total executions in total"
