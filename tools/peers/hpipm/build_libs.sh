#!/bin/sh
# Build BLASFEO (X64_INTEL_HASWELL, LA=HIGH_PERFORMANCE, static) and HPIPM
# (TARGET=AVX, against that BLASFEO) from checkouts in $PEERS/blasfeo and
# $PEERS/hpipm, one job at a time, and install both into $PEERS/install.
set -eu
PEERS=${PEERS:?set PEERS to the folder holding the blasfeo and hpipm checkouts}
cd "$PEERS/blasfeo"
make -j1 static_library TARGET=X64_INTEL_HASWELL LA=HIGH_PERFORMANCE
make install_static PREFIX="$PEERS/install" TARGET=X64_INTEL_HASWELL LA=HIGH_PERFORMANCE
cd "$PEERS/hpipm"
make -j1 static_library TARGET=AVX BLASFEO_PATH="$PEERS/install/blasfeo"
make install_static PREFIX="$PEERS/install"
