#!/usr/bin/env bash
# Runs every DEM fuzz target for SECONDS (default 600) each, one after another, from the
# project root: corpora in fuzz/corpus/<target>, crashes in fuzz/artifacts/<target>.
set -u
secs=${1:-600}
cd "$(dirname "$0")/.."
# The real small GeoTIFFs of ../shared/terrain join the corpus at run time (read in place,
# never committed), each behind the 8 window-choice bytes the harness expects.
mkdir -p fuzz/corpus/geotiff
for f in ../shared/terrain/geotiff/terra_elev_luxembourg.tif; do
  [ -f "$f" ] && { head -c 8 /dev/zero; cat "$f"; } > "fuzz/corpus/geotiff/shared-$(basename "$f").bin"
done
for t in geotiff dted asc hgt; do
  mkdir -p fuzz/corpus/$t
  cargo +nightly fuzz run -O $t fuzz/corpus/$t fuzz/seeds/$t -- \
    -max_total_time=$secs -rss_limit_mb=2048 -timeout=10 -print_final_stats=1 \
    > fuzz/$t.log 2>&1
  echo "$t: exit $?" >> fuzz/summary.log
done
