#!/bin/sh
# Builds the kilolib bot policy_bot.c into $OUT/policy_bot.elf and .hex: the one build line
# of the example (CI runs this script against the kilolib link-test stand-in).
#
#   cargo xtask avr-build                    # target/robot/libkilopolicy.a, kilopolicy.h
#   host-trainer export ... --c-header       # policy.h, here or in $POLICY
#   KILOLIB=$HOME/kilolib ./build.sh         # kilolib built with its own `make`
#
# Settings (environment):
#   KILOLIB     kilolib's folder: kilolib.h, and build/kilolib.a unless KILOLIB_A says
#   KILOLIB_A   the kilolib archive               [$KILOLIB/build/kilolib.a]
#   KILOPOLICY  libkilopolicy.a and kilopolicy.h  [target/robot of this repository]
#   KILOPOLICY_LIB  the archive in $KILOPOLICY    [libkilopolicy.a; libkilopolicy-streaming.a
#               also runs streaming images]
#   POLICY      the folder holding policy.h       [.]
#   OUT         where the ELF and HEX go          [.]
#   BOT         the program beside this script    [policy_bot; calibrate_bot measures the
#               robot's turn rate into EEPROM 0xC0]
#   NAME        their base name                   [$BOT]
#   CFLAGS      extra compiler flags, e.g. -DKP_POLICY_IN_REGION to read the policy region
#
# Nothing else is needed: libkilopolicy.a holds no runtime routines of its own, so libgcc's
# and avr-libc's (shared with kilolib) serve both, and -mrelax turns calls within reach into
# the 2-byte rcall.
set -eu
here=$(cd "$(dirname "$0")" && pwd)
: "${KILOLIB:?set KILOLIB to kilolib's folder (kilolib.h, build/kilolib.a)}"
KILOLIB_A=${KILOLIB_A:-$KILOLIB/build/kilolib.a}
KILOPOLICY=${KILOPOLICY:-$here/../../../target/robot}
POLICY=${POLICY:-.}
OUT=${OUT:-.}
BOT=${BOT:-policy_bot}
NAME=${NAME:-$BOT}
KILOPOLICY_LIB=${KILOPOLICY_LIB:-libkilopolicy.a}
# shellcheck disable=SC2086 # CFLAGS is a list of flags
avr-gcc -mmcu=atmega328p -Os -mrelax -DF_CPU=8000000 -Wall ${CFLAGS:-} \
    -I"$KILOLIB" -I"$KILOPOLICY" -I"$POLICY" "$here/$BOT.c" \
    "$KILOLIB_A" "$KILOPOLICY/$KILOPOLICY_LIB" -Wl,--gc-sections -o "$OUT/$NAME.elf"
avr-objcopy -O ihex -R .eeprom "$OUT/$NAME.elf" "$OUT/$NAME.hex"
