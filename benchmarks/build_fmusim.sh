#!/bin/sh
# Build the C `fmusim` of modelica/Reference-FMUs against Debian's libraries, for the C-master
# anchor of benchmarks/bench_master.py (a build output: never committed).
#
#   sh benchmarks/build_fmusim.sh SRC [OUT]
#
# SRC: a checkout of modelica/Reference-FMUs that still has fmusim/ (the last such commit is
#      the parent of 7b3fc08 "Remove fmusim and FMI 1.0 FMUs", tagged after v0.0.39; leave out
#      fmusim-gui/, which is not needed), e.g.
#        git --git-dir=REPO.git archive 7b3fc08^ -- . ':(exclude)fmusim-gui' | tar -x -C SRC
# OUT: where the binary goes (default SRC/fmusim-build/fmusim).
#
# Needs (Debian 12): apt-get install -y gcc libxml2-dev zlib1g-dev libminizip-dev libsundials-dev
# Upstream's CMake downloads and builds zlib, libxml2 and CVODE 7 itself (no network here); this
# compiles the same sources with the system's libraries instead. Debian 12 has SUNDIALS 6.4,
# whose SUNContext_Create takes a plain pointer where 7 has SUN_COMM_NULL: defined as NULL.
# Then: export CKC_FMUSIM=OUT (or bench_master.py --fmusim OUT).
set -eu
SRC=${1:?usage: build_fmusim.sh REFERENCE_FMUS_SRC [OUT]}
OUT=${2:-$SRC/fmusim-build/fmusim}
[ -f "$SRC/fmusim/fmusim.c" ] || { echo "no fmusim/fmusim.c under $SRC (a commit before 7b3fc08 is needed)" >&2; exit 2; }
mkdir -p "$(dirname "$OUT")"
S=$SRC
cc -O2 -std=gnu11 -w -o "$OUT" \
  -I"$S/fmusim" -I"$S/include" -I/usr/include/libxml2 -I/usr/include/minizip \
  -DFMUSIM_VERSION="\"v0.0.39+\"" -DSUN_COMM_NULL=NULL \
  "$S/src/FMI.c" "$S/src/FMI1.c" "$S/src/FMI2.c" "$S/src/FMI3.c" \
  "$S/src/structured_variable_name.yy.c" "$S/src/structured_variable_name.tab.c" \
  "$S"/fmusim/*.c \
  -lxml2 -lminizip -lz -lsundials_cvode -lsundials_nvecserial -ldl -lm
echo "built $OUT"
