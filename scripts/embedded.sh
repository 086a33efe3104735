#!/usr/bin/env bash
# The filters as Cortex-M4F firmware, run and measured under QEMU (docs/firmware.md):
# builds examples/firmware's four images for thumbv7em-none-eabihf (the fused and the paper's
# gyro filter; the fused filter alone; each in f64 and in f32), runs each on QEMU's mps2-an386 (a Cortex-M4 with FPU)
# with -icount shift=0 (one instruction = one virtual nanosecond, read through SysTick), runs the
# same replays on the host, compares the final states bit for bit, and reports the flash size of
# the images, the RAM of one filter, the soft-double routines linked and the instructions per
# wheel step and per GNSS update. Its last two lines, for the images of the fused filter alone:
#   embedded: fused f64: flash N B, state N B, N instructions per wheel step, N per GNSS update, QEMU matches host
#   embedded: fused f32: flash N B, state N B, N instructions per wheel step, N per GNSS update, QEMU matches host
# ("QEMU matches host" only when it does). Where the target or QEMU cannot be had, it says so and
# exits 0. It exits 1 when a build or the QEMU run fails or the states differ.
# The images and the host replay build wsnav-core's firmware feature set (without `full`: no
# GNSS latency scan, no undoing of what unsigned wheels learnt backwards; docs/firmware.md);
# EMBEDDED_FEATURES=full builds both with every part of the filters.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
MANIFEST=examples/firmware/Cargo.toml
TARGET=thumbv7em-none-eabihf
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$ROOT/target}/firmware"
export CARGO_TERM_COLOR="${CARGO_TERM_COLOR:-never}"
OUT="$CARGO_TARGET_DIR/embedded"
# The same features for the images and the host replay, so that both compute the same.
FEATURES=()
[ -z "${EMBEDDED_FEATURES:-}" ] || FEATURES=(--features "$EMBEDDED_FEATURES")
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

step "build the firmware ($TARGET, release: opt-level 2, fat LTO, one codegen unit)"
# Four images: wsnav-firmware (the fused and the paper's gyro filter) and wsnav-firmware-fused
# (the fused filter alone), and the same in f32 (-f32: the image the firmware goals are about).
cargo build --release --manifest-path "$MANIFEST" --target "$TARGET" "${FEATURES[@]}"
BIN="$CARGO_TARGET_DIR/$TARGET/release"

step "build the same replay for the host"
cargo build --profile host --manifest-path "$MANIFEST" -p wsnav-firmware-host "${FEATURES[@]}"
HOST="$CARGO_TARGET_DIR/host/wsnav-firmware-host"

IMAGES="wsnav-firmware wsnav-firmware-fused wsnav-firmware-f32 wsnav-firmware-fused-f32"
# The images whose QEMU state differed from the host's.
differ=""
# run IMAGE [HOST ARGS]: the image under QEMU and the replay on the host, their states compared.
run() {
    local image=$1
    shift
    "$HOST" "$@" > "$OUT/$image.host.txt"
    step "$image under QEMU (mps2-an386, -icount shift=0)"
    local rc=0
    timeout 120 qemu-system-arm -M mps2-an386 -cpu cortex-m4 -nographic -monitor none -serial none \
        -semihosting-config enable=on,target=native -icount shift=0 -kernel "$BIN/$image" \
        > "$OUT/$image.txt" 2> "$OUT/$image.err" || rc=$?
    cat "$OUT/$image.txt"
    if [ "$rc" != 0 ]; then
        cat "$OUT/$image.err" >&2
        echo "embedded: the QEMU run of $image failed (exit $rc)" >&2
        exit 1
    fi
    grep '^state ' "$OUT/$image.txt" > "$OUT/$image.state" || true
    grep '^state ' "$OUT/$image.host.txt" > "$OUT/$image.host.state" || true
    if [ -s "$OUT/$image.host.state" ] && cmp -s "$OUT/$image.state" "$OUT/$image.host.state"; then
        echo "QEMU against the host: the $(wc -l < "$OUT/$image.state") state lines (every estimate field, the EKF state vector and the covariance's checksum, as f64 bits) are identical"
    else
        echo "QEMU against the host: the final states differ (< QEMU, > host):"
        diff "$OUT/$image.state" "$OUT/$image.host.state" || true
        differ="$differ $image"
    fi
    # "a 100002-instruction loop measured N": the clock's scale, checked to one SysTick count (40).
    local expected="" measured=""
    read -r expected measured < <(sed -n 's/.*a \([0-9]*\)-instruction loop measured \([0-9]*\).*/\1 \2/p' "$OUT/$image.txt") || true
    if [ -z "$measured" ] || [ $((measured - expected)) -gt 40 ] || [ $((expected - measured)) -gt 40 ]; then
        echo "the calibration loop of $expected instructions measured $measured: the clock is not counting instructions" >&2
        exit 1
    fi
}
run wsnav-firmware
run wsnav-firmware-fused --fused-only
run wsnav-firmware-f32 --f32
run wsnav-firmware-fused-f32 --fused-only --f32

step "instructions (mean, min and max per push, from SysTick under -icount shift=0)"
# cost IMAGE FILTER KIND FIELD: from "cost FILTER KIND count N mean N min N max N instructions".
cost() { awk -v f="$2" -v k="$3" -v c="$4" '$1 == "cost" && $2 == f && $3 == k { print $c }' "$OUT/$1.txt"; }
for image in $IMAGES; do
    for f in fused gyro; do
        for k in wheels gyro fix velocity; do
            [ -n "$(cost $image $f $k 5)" ] || continue
            printf '%-24s %-5s %-8s push: mean %7s, min %7s, max %7s instructions (%s pushes)\n' "$image" "$f" "$k" \
                "$(cost $image $f $k 7)" "$(cost $image $f $k 9)" "$(cost $image $f $k 11)" "$(cost $image $f $k 5)"
        done
    done
done
# per_step IMAGE: "WHEEL_STEP GNSS_UPDATE" of the fused filter (means; a GNSS update is one epoch:
# the fix and the velocity).
per_step() { echo "$(cost "$1" fused wheels 7) $(($(cost "$1" fused fix 7) + $(cost "$1" fused velocity 7)))"; }
for image in wsnav-firmware-fused wsnav-firmware-fused-f32; do
    read -r wheel_step gnss_update < <(per_step $image)
    echo "$image: $wheel_step instructions per wheel step (mean; every 16th step also propagates the covariance), $gnss_update per GNSS update (one epoch: the fix's $(cost $image fused fix 7) and the velocity's $(cost $image fused velocity 7), means)"
done

step "flash and RAM"
declare -A flash
drive=$(stat -c %s examples/firmware/drive.bin)
for image in $IMAGES; do
    [ -n "$SIZE" ] || break
    echo "$image:"
    "$SIZE" -A "$BIN/$image" | awk '$1 ~ /^\.(vector_table|text|rodata|data|bss|uninit)$/ { print "  " $0 }'
    # What is written to flash: the vector table, code, read-only data and .data's initial values.
    bytes=$("$SIZE" -A "$BIN/$image" | awk '$1 ~ /^\.(vector_table|text|rodata|data)$/ { s += $2 } END { print s }')
    echo "  flash: $bytes B, of which the embedded drive is $drive B (the rest: $((bytes - drive)) B)"
    flash[$image]=$bytes
done
[ -n "$SIZE" ] || echo "no llvm-size: flash not measured"
# ram IMAGE N: the RAM of the fused (N=1) or the gyro filter (N=2), from the image's report.
ram() { sed -n "s/^ram fused \([0-9]*\) B, gyro \([0-9]*\) B.*/\\$2/p" "$OUT/$1.txt"; }
echo "RAM of one filter on $TARGET (core::mem::size_of): FusedFilter $(ram wsnav-firmware 1) B, GyroFilter $(ram wsnav-firmware 2) B in f64; $(ram wsnav-firmware-f32 1) B and $(ram wsnav-firmware-f32 2) B in f32"
for image in $IMAGES; do
    echo "$image: $(grep '^stack: ' "$OUT/$image.txt")"
done

step "soft-double routines linked (the Cortex-M4F's FPU is single precision)"
if [ -n "$NM" ]; then
    # Defined symbols: __aeabi_d* (add, sub, mul, div, compare, to-integer, to-float), the integer
    # to double conversions and compiler_builtins' __adddf3-style names (mangled, name last).
    soft_re='(__aeabi_d[a-z0-9]+|__aeabi_[a-z]+2d|_*(add|sub|mul|div)df3|_*(eq|ne|lt|le|gt|ge|un)df2|_*(fix|fixuns)dfsi|_*(float|floatun)sidf|_*extendsfdf2|_*truncdfsf2)$'
    for image in wsnav-firmware-fused wsnav-firmware-fused-f32; do
        ELF="$BIN/$image"
        "$NM" "$ELF" | awk '$2 ~ /^[tT]$/ { print $3 }' | grep -E "$soft_re" | sed -E 's/.*[0-9]_(_*[a-z]+df3)$/\1/' | sort -u > "$OUT/$image.softdouble.txt" || true
        echo "$image: $(wc -l < "$OUT/$image.softdouble.txt") routines: $(tr '\n' ' ' < "$OUT/$image.softdouble.txt")"
        if [ -n "$OBJDUMP" ]; then
            calls=$("$OBJDUMP" -d "$ELF" | grep -E $'\tb(l|\.w)?\t' | grep -cE "<(__aeabi_d[a-z0-9]+|__aeabi_[a-z]+2d|[^>]*(add|sub|mul|div)df3)>" || true)
            echo "  $calls call sites (bl/b to them in the image)"
        fi
    done
fi

elapsed=$((SECONDS - started))
echo
echo "embedded.sh took ${elapsed} s (the last two lines: the fused filter alone, wsnav-firmware-fused and wsnav-firmware-fused-f32)"
echo "embedded: the images hold $(sed -n 's/^image: .*; wsnav-core features: //p' "$OUT/wsnav-firmware-fused-f32.txt") (wsnav-core's optional parts, + in, - out; EMBEDDED_FEATURES=${EMBEDDED_FEATURES:-})"
# summary SCALAR IMAGE: the line for one image of the fused filter alone.
summary() {
    local matches=", QEMU matches host"
    case " $differ " in *" $2 "*) matches="" ;; esac
    read -r wheel_step gnss_update < <(per_step "$2")
    echo "embedded: fused $1: flash ${flash[$2]:-?} B, state $(ram "$2" 1) B, ${wheel_step:-?} instructions per wheel step, ${gnss_update:-?} per GNSS update${matches}"
}
summary f64 wsnav-firmware-fused
summary f32 wsnav-firmware-fused-f32
[ -z "$differ" ] || exit 1
