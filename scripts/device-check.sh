#!/usr/bin/env bash
# The whole check on a machine with a GPU, in one run, into one JSON file:
#   1. the GPU test executables (tests/gpu.rs, gpu_stages.rs, gpu_layout.rs, shaders.rs);
#   2. `noe bench --json` at each of SIZES candidates for case 1 (flat, simplified) and LTP
#      over hills, with each of DEVICE_BATCHES (the device's batch of the kernel), and case 1
#      in f64 at F64_SIZE (1048576);
#   3. `noe plan` of every paper case and of a real-terrain scenario, --backend gpu and cpu.
# It needs no Rust toolchain there: build here with `cargo build --release` and
# `cargo test --release --no-run`, and it finds `noe` and the test executables under
# BIN_DIR (default target/release). Where `ldconfig -p | grep libvulkan` finds no loader it
# unpacks the Debian packages in .gl/ (see scripts/README or the README's "Hardware run")
# and points VK_DRIVER_FILES at the NVIDIA ICD when there is one.
#
# Usage: scripts/device-check.sh [OUT.json]   (env: BIN_DIR, SIZES, DEVICE_BATCHES, STEPS,
#        F64_SIZE, PLANS, REAL, SKIP_TESTS=1, PLAN_ARGS)
set -uo pipefail
cd "$(dirname "$0")/.."
out=${1:-device-check.json}
bin_dir=${BIN_DIR:-target/release}
noe=$bin_dir/noe
sizes=${SIZES:-"65536 1048576 16777216"}
batches=${DEVICE_BATCHES:-"262144 1048576"}
steps=${STEPS:-1000}
f64_size=${F64_SIZE:-1048576}
plans=${PLANS:-"collision-avoidance passing coordinated-arrival-hills"}
real=${REAL:-coordinated-arrival}
start=$(date +%s)

if ! ldconfig -p 2>/dev/null | grep -q libvulkan; then
  if ls .gl/*.deb >/dev/null 2>&1; then
    for f in .gl/*.deb; do dpkg -x "$f" /; done
    ldconfig
  else
    echo "device-check: no Vulkan loader and no .gl/*.deb to unpack; the GPU steps will fail" >&2
  fi
fi
for icd in /usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json /usr/share/vulkan/icd.d/nvidia_icd.json /etc/vulkan/icd.d/nvidia_icd.json; do
  if [ -z "${VK_DRIVER_FILES:-}" ] && [ -f "$icd" ]; then export VK_DRIVER_FILES=$icd; fi
done
egl=/usr/local/nvidia/share/glvnd/egl_vendor.d/10_nvidia.json
[ -f "$egl" ] && export __EGL_VENDOR_LIBRARY_FILENAMES=$egl

tmp=$(mktemp -d)
first=1
json() { # step name, rc, seconds, file holding the step's output (JSON or text)
  local body
  if head -c1 "$4" 2>/dev/null | grep -q '[{[]'; then body=$(cat "$4"); else
    body=$(tail -c 4000 "$4" | sed 's/\\/\\\\/g; s/"/\\"/g; s/\t/ /g' | awk '{printf "%s\\n", $0}' | sed 's/^/"/; s/$/"/'); fi
  [ -z "$body" ] && body='""'
  if [ $first = 1 ]; then first=0; else echo "," >> "$tmp/all"; fi
  printf '{"step": "%s", "rc": %s, "seconds": %s, "output": %s}' "$1" "$2" "$3" "$body" >> "$tmp/all"
}
step() { # name, command...
  local name=$1; shift
  local t0; t0=$(date +%s.%N)
  "$@" > "$tmp/o" 2> "$tmp/e"
  local rc=$?
  local t1; t1=$(date +%s.%N)
  [ -s "$tmp/o" ] || cp "$tmp/e" "$tmp/o"
  json "$name" "$rc" "$(awk "BEGIN{print $t1 - $t0}")" "$tmp/o"
  echo "device-check: $name rc=$rc" >&2
}

: > "$tmp/all"
step adapter "$noe" bench scenarios/collision-avoidance.toml --backend gpu --population 4096 --steps 10 --json
if [ -z "${SKIP_TESTS:-}" ]; then
  for t in gpu gpu_stages gpu_layout shaders; do
    exe=$(ls -t "$bin_dir"/deps/$t-* 2>/dev/null | grep -v '\.d$' | head -1)
    if [ -n "$exe" ]; then step "test-$t" env CI=true "$exe" --test-threads 1; else
      echo "no test executable for $t under $bin_dir/deps" > "$tmp/o"; json "test-$t" 1 0 "$tmp/o"; fi
  done
fi
for n in $sizes; do
  for b in $batches; do
    step "bench-case1-flat-$n-batch$b" "$noe" bench scenarios/collision-avoidance.toml --backend gpu --population "$n" --device-batch "$b" --steps "$steps" --repeat 1 --json
    step "bench-hills-ltp-$n-batch$b" "$noe" bench scenarios/coordinated-arrival-hills.toml --backend gpu --model ltp --population "$n" --device-batch "$b" --steps "$steps" --repeat 1 --json
  done
done
# The f64 kernels where the adapter has SHADER_F64 (an error step where it has not).
step "bench-case1-flat-f64-$f64_size" "$noe" bench scenarios/collision-avoidance.toml --backend gpu --precision f64 --population "$f64_size" --steps "$steps" --repeat 1 --json
for sc in $plans $real; do
  for be in gpu cpu; do
    step "plan-$sc-$be" bash -c "'$noe' plan scenarios/$sc.toml --backend $be --quiet --out '$tmp/plan-$sc-$be' ${PLAN_ARGS:-} > /dev/null 2>&1; cat '$tmp/plan-$sc-$be/result.json'"
  done
done
{ echo "{\"started\": $start, \"seconds\": $(( $(date +%s) - start )), \"host\": \"$(hostname)\", \"steps\": ["; cat "$tmp/all"; echo "]}"; } > "$out"
echo "device-check: wrote $out" >&2
rm -rf "$tmp"
