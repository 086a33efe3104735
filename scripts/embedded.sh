#!/usr/bin/env bash
# The filters as Cortex-M4F firmware, run and measured under QEMU (docs/firmware.md):
# builds examples/firmware for thumbv7em-none-eabihf, runs it on QEMU's mps2-an386 (a Cortex-M4
# with FPU) with -icount shift=0 (one instruction = one virtual nanosecond, read through SysTick),
# runs the same replay on the host, compares the final states bit for bit, and reports the flash
# size of the image, the RAM of one filter, the soft-double routines linked and the instructions
# per wheel step and per GNSS update. Its last line:
#   embedded: fused f64: flash N B, state N B, N instructions per wheel step, N per GNSS update, QEMU matches host
# ("QEMU matches host" only when it does). Where the target or QEMU cannot be had, it says so and
# exits 0. It exits 1 when a build or the QEMU run fails or the states differ.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
MANIFEST=examples/firmware/Cargo.toml
TARGET=thumbv7em-none-eabihf
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$ROOT/target}/firmware"
export CARGO_TERM_COLOR="${CARGO_TERM_COLOR:-never}"
OUT="$CARGO_TARGET_DIR/embedded"
mkdir -p "$OUT"
started=$SECONDS

step() { printf '\n== %s\n' "$*"; }
skip() {
    echo "embedded: skipped: $*"
    exit 0
}

step "tools"
if ! rustup target list --installed 2>/dev/null | grep -qx "$TARGET"; then
    echo "the $TARGET target is not installed; trying: rustup target add $TARGET"
    rustup target add "$TARGET" || skip "the $TARGET target cannot be installed (rustup target add $TARGET)"
fi
if ! command -v qemu-system-arm > /dev/null; then
    echo "qemu-system-arm is missing; trying: apt-get install -y qemu-system-arm"
    if [ "$(id -u)" = 0 ] && command -v apt-get > /dev/null; then
        apt-get install -y qemu-system-arm > /dev/null 2>&1 ||
            { apt-get update > /dev/null 2>&1 && apt-get install -y qemu-system-arm > /dev/null 2>&1; } || true
    fi
    command -v qemu-system-arm > /dev/null || skip "qemu-system-arm cannot be installed (apt-get install qemu-system-arm)"
fi
SIZE=$(command -v llvm-size || ls /usr/bin/llvm-size-* 2> /dev/null | head -1 || true)
NM=$(command -v llvm-nm || command -v nm || true)
OBJDUMP=$(command -v llvm-objdump || ls /usr/bin/llvm-objdump-* 2> /dev/null | head -1 || true)
echo "rustc $(rustc --version | cut -d' ' -f2), $(qemu-system-arm --version | head -1)"

step "build the firmware ($TARGET, release: opt-level 3, fat LTO, one codegen unit)"
cargo build --release --manifest-path "$MANIFEST" --target "$TARGET"
ELF="$CARGO_TARGET_DIR/$TARGET/release/wsnav-firmware"

step "build and run the same replay on the host"
cargo build --profile host --manifest-path "$MANIFEST" -p wsnav-firmware-host
"$CARGO_TARGET_DIR/host/wsnav-firmware-host" > "$OUT/host.txt"

step "run it under QEMU (mps2-an386, -icount shift=0)"
set +e
timeout 120 qemu-system-arm -M mps2-an386 -cpu cortex-m4 -nographic -monitor none -serial none \
    -semihosting-config enable=on,target=native -icount shift=0 -kernel "$ELF" \
    > "$OUT/qemu.txt" 2> "$OUT/qemu.err"
rc=$?
set -e
cat "$OUT/qemu.txt"
if [ "$rc" != 0 ]; then
    cat "$OUT/qemu.err" >&2
    echo "embedded: the QEMU run failed (exit $rc)" >&2
    exit 1
fi

step "QEMU against the host"
grep '^state ' "$OUT/qemu.txt" > "$OUT/qemu.state" || true
grep '^state ' "$OUT/host.txt" > "$OUT/host.state" || true
matches=""
if [ -s "$OUT/host.state" ] && cmp -s "$OUT/qemu.state" "$OUT/host.state"; then
    echo "the $(wc -l < "$OUT/host.state") state lines (every estimate field, the EKF state vector and the covariance's checksum, as f64 bits) are identical"
    matches=", QEMU matches host"
else
    echo "the final states differ (< QEMU, > host):"
    diff "$OUT/qemu.state" "$OUT/host.state" || true
fi

step "instructions"
# "a 100002-instruction loop measured N": the clock's scale, checked to one SysTick count (40).
read -r loop_expected loop_measured < <(sed -n 's/.*a \([0-9]*\)-instruction loop measured \([0-9]*\).*/\1 \2/p' "$OUT/qemu.txt")
if [ $((loop_measured - loop_expected)) -gt 40 ] || [ $((loop_expected - loop_measured)) -gt 40 ]; then
    echo "the calibration loop of $loop_expected instructions measured $loop_measured: the clock is not counting instructions" >&2
    exit 1
fi
echo "calibration: a $loop_expected-instruction loop measured $loop_measured (one SysTick count is 40 instructions)"
cost() { awk -v f="$1" -v k="$2" -v c="$3" '$1 == "cost" && $2 == f && $3 == k { print $c }' "$OUT/qemu.txt"; }
for f in fused gyro; do
    for k in wheels gyro fix velocity; do
        printf '%-5s %-8s push: mean %8s, max %8s instructions (%s pushes)\n' "$f" "$k" "$(cost $f $k 7)" "$(cost $f $k 9)" "$(cost $f $k 5)"
    done
done
wheel_step=$(cost fused wheels 7)
gnss_update=$(($(cost fused fix 7) + $(cost fused velocity 7)))
echo "fused: $wheel_step instructions per wheel step (mean, every 16th step also propagates the covariance), $gnss_update per GNSS update (one epoch: the fix's $(cost fused fix 7) and the velocity's $(cost fused velocity 7), means)"

step "flash and RAM"
flash=""
if [ -n "$SIZE" ]; then
    "$SIZE" -A "$ELF" | awk '$1 ~ /^\.(vector_table|text|rodata|data|bss|uninit)$/'
    # What is written to flash: the vector table, code, read-only data and .data's initial values.
    flash=$("$SIZE" -A "$ELF" | awk '$1 ~ /^\.(vector_table|text|rodata|data)$/ { s += $2 } END { print s }')
    drive=$(stat -c %s examples/firmware/drive.bin)
    echo "flash: $flash B, of which the embedded drive is $drive B (the rest: $((flash - drive)) B)"
else
    echo "no llvm-size: flash not measured"
fi
state=$(sed -n 's/^ram fused \([0-9]*\) B, gyro \([0-9]*\) B.*/\1/p' "$OUT/qemu.txt")
gyro_state=$(sed -n 's/^ram fused \([0-9]*\) B, gyro \([0-9]*\) B.*/\2/p' "$OUT/qemu.txt")
echo "RAM of one filter on $TARGET (core::mem::size_of): FusedFilter $state B, GyroFilter $gyro_state B"

step "soft-double routines linked (the Cortex-M4F's FPU is single precision)"
if [ -n "$NM" ]; then
    # Defined symbols: __aeabi_d* (add, sub, mul, div, compare, to-integer, to-float), the integer
    # to double conversions and compiler_builtins' __adddf3-style names (mangled, name last).
    soft_re='(__aeabi_d[a-z0-9]+|__aeabi_[a-z]+2d|_*(add|sub|mul|div)df3|_*(eq|ne|lt|le|gt|ge|un)df2|_*(fix|fixuns)dfsi|_*(float|floatun)sidf|_*extendsfdf2|_*truncdfsf2)$'
    "$NM" "$ELF" | awk '$2 ~ /^[tT]$/ { print $3 }' | grep -E "$soft_re" | sed -E 's/.*[0-9](_*[a-z]+df3)$/\1/' | sort -u > "$OUT/softdouble.txt" || true
    echo "$(wc -l < "$OUT/softdouble.txt") routines: $(tr '\n' ' ' < "$OUT/softdouble.txt")"
    if [ -n "$OBJDUMP" ]; then
        calls=$("$OBJDUMP" -d "$ELF" | grep -E $'\tb(l|\.w)?\t' | grep -cE "<(__aeabi_d[a-z0-9]+|__aeabi_[a-z]+2d|[^>]*(add|sub|mul|div)df3)>" || true)
        echo "$calls call sites (bl/b to them in the image)"
    fi
fi

elapsed=$((SECONDS - started))
echo
echo "embedded.sh took ${elapsed} s"
echo "embedded: fused f64: flash ${flash:-?} B, state ${state:-?} B, ${wheel_step:-?} instructions per wheel step, ${gnss_update:-?} per GNSS update${matches}"
[ -n "$matches" ] || exit 1
