#!/usr/bin/env bash
# Load benchmark of the building server (wayfinder-server) on SQLite and
# PostgreSQL: GPS lookup, POI search and full-map tile download under wrk,
# and the single full-map download time with curl. See ops/bench/README.md.
#
# Usage: ops/bench/run.sh            (from anywhere; needs root for apt-get
#                                     only if wrk is missing)
# Settings (environment):
#   BENCH_DATABASES   "sqlite postgres"                    which stores
#   BENCH_DURATION    15s        wrk duration per endpoint
#   BENCH_WARMUP      3s         wrk warm-up per endpoint (not reported)
#   BENCH_THREADS     2          wrk threads
#   BENCH_CONNECTIONS 32         wrk connections
#   BENCH_BUILDINGS   1000       buildings seeded over the city
#   BENCH_RADIUS_M    500        GPS lookup radius
#   BENCH_OUT         /tmp/bench work dir: databases, logs, wrk output, results.md
#   BENCH_PG          postgres://postgres@127.0.0.1:5432/test   (schema "bench" is dropped and recreated)
#   BENCH_NO_BUILD    1 to skip cargo build (use the existing release binary)
#   BENCH_NOISY_CORES 0.2        flag a run as noisy when other processes used more cores
#   BENCH_NOISY_RETRIES 2        measure a noisy run again, at most this many times
#   BENCH_REVISION    what to call the measured source in the table (default: git commit)
#   BENCH_SERVER_ARGS extra server flags (default: --no-zenoh where the server has it)
#   CARGO_TARGET_DIR  where cargo puts the binary (default: the workspace's target/)
#
# Only the loopback address is used; every wrk run is bounded in time.
# Exits non-zero if anything failed, including any non-2xx response or
# socket error during a measured run (the table marks such rows INVALID).
set -euo pipefail

HERE=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
ROOT=$(cd "$HERE/../.." && pwd)
DATABASES=${BENCH_DATABASES:-"sqlite postgres"}
DURATION=${BENCH_DURATION:-15s}
WARMUP=${BENCH_WARMUP:-3s}
THREADS=${BENCH_THREADS:-2}
CONNS=${BENCH_CONNECTIONS:-32}
BUILDINGS=${BENCH_BUILDINGS:-1000}
RADIUS_M=${BENCH_RADIUS_M:-500}
OUT=${BENCH_OUT:-/tmp/bench}
PG_BASE=${BENCH_PG:-postgres://postgres@127.0.0.1:5432/test}
TOKEN=secret
BIN="${CARGO_TARGET_DIR:-$ROOT/target}/release/wayfinder-server"
MAP_TARGET_MS=50
# A run during which other processes used more than this many cores is
# flagged as noisy (e.g. a cargo build beside the benchmark).
NOISY_CORES=${BENCH_NOISY_CORES:-0.2}
# ... and measured again, up to this many times.
NOISY_RETRIES=${BENCH_NOISY_RETRIES:-2}

log() { printf '[bench %s] %s\n' "$(date +%H:%M:%S)" "$*" >&2; }
fail() { log "error: $*"; exit 1; }

mkdir -p "$OUT"
rm -f "$OUT"/wrk-* "$OUT"/server-* "$OUT"/state-* "$OUT"/ids-* "$OUT"/results.* "$OUT"/*.tsv
RESULTS="$OUT/results.tsv"
: >"$RESULTS"
FAILED=0
NOISY=0

# --- (a) wrk -------------------------------------------------------------
if ! command -v wrk >/dev/null 2>&1; then
    log "installing wrk"
    apt-get install -y wrk >/dev/null || { apt-get update >/dev/null && apt-get install -y wrk >/dev/null; }
fi
command -v wrk >/dev/null || fail "wrk is not installed"
command -v curl >/dev/null || fail "curl is not installed"
command -v python3 >/dev/null || fail "python3 is not installed"

# --- (b) build -----------------------------------------------------------
if [[ "${BENCH_NO_BUILD:-0}" != 1 ]]; then
    log "building the release server (slow on 2 cores the first time)"
    (cd "$ROOT" && cargo build --release -p wayfinder-server)
fi
[[ -x "$BIN" ]] || fail "no server binary at $BIN"
# Extra server flags. By default the Zenoh face is switched off where the
# server has one (it would listen on the fixed tcp/127.0.0.1:7447, which a
# server or test already running on the machine may hold); the benchmark
# measures HTTP only.
if [[ -z "${BENCH_SERVER_ARGS+set}" ]]; then
    BENCH_SERVER_ARGS=""
    server_help=$("$BIN" --help 2>/dev/null || true)
    if [[ "$server_help" == *--no-zenoh* ]]; then BENCH_SERVER_ARGS="--no-zenoh"; fi
fi
read -r -a SERVER_ARGS <<<"$BENCH_SERVER_ARGS"

# --- servers -------------------------------------------------------------
SERVER_PID=""
stop_server() {
    if [[ -n "$SERVER_PID" ]] && kill -0 "$SERVER_PID" 2>/dev/null; then
        kill -TERM "$SERVER_PID" 2>/dev/null || true
        for _ in $(seq 50); do kill -0 "$SERVER_PID" 2>/dev/null || break; sleep 0.1; done
        kill -KILL "$SERVER_PID" 2>/dev/null || true
        wait "$SERVER_PID" 2>/dev/null || true
    fi
    SERVER_PID=""
}
trap stop_server EXIT

free_port() {
    python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'
}

# start_server DB: a fresh, empty store; sets PORT, BASE, DB_URL, SERVER_PID.
start_server() {
    local db=$1
    case "$db" in
        sqlite)
            rm -rf "$OUT/sqlite" && mkdir -p "$OUT/sqlite"
            DB_URL="sqlite://$OUT/sqlite/w.db"
            ;;
        postgres)
            command -v psql >/dev/null || fail "psql is not installed"
            local hostpart=${PG_BASE#postgres://}
            PGOPTIONS='-c client_min_messages=warning' psql "$PG_BASE" -q -v ON_ERROR_STOP=1 \
                -c 'DROP SCHEMA IF EXISTS bench CASCADE' -c 'CREATE SCHEMA bench' >/dev/null \
                || fail "cannot reset schema bench at ${hostpart#*@}"
            DB_URL="$PG_BASE?options=-csearch_path%3Dbench"
            ;;
        *) fail "unknown database $db" ;;
    esac
    PORT=$(free_port)
    BASE="http://127.0.0.1:$PORT"
    WAYFINDER_ADMIN_TOKEN=$TOKEN "$BIN" --db "$DB_URL" --http "127.0.0.1:$PORT" "${SERVER_ARGS[@]}" \
        >"$OUT/server-$db.log" 2>&1 &
    SERVER_PID=$!
    for _ in $(seq 300); do
        kill -0 "$SERVER_PID" 2>/dev/null || { cat "$OUT/server-$db.log" >&2; fail "the $db server exited at start"; }
        curl -fs -o /dev/null "$BASE/healthz" && return 0
        sleep 0.1
    done
    fail "the $db server did not answer /healthz in 30 s"
}

# --- measuring -----------------------------------------------------------
# wrk_run DB NAME SCRIPT PATH [ARGS...]: warm-up, then the measured run;
# appends a row to $RESULTS.
wrk_run() {
    local db=$1 name=$2 script=$3 path=$4
    shift 4
    local slug
    slug=$(tr ' A-Z' '-a-z' <<<"$name")
    local out="$OUT/wrk-$db-$slug.txt"
    log "$db / $name: warm-up $WARMUP, then $DURATION ($THREADS threads, $CONNS connections)"
    wrk -t"$THREADS" -c"$CONNS" -d"$WARMUP" --timeout 10s -s "$HERE/$script" "$BASE$path" -- "$@" \
        >"$OUT/wrk-$db-$slug-warmup.txt" 2>&1 || fail "wrk warm-up failed: $(cat "$OUT/wrk-$db-$slug-warmup.txt")"
    local attempt line cpu any_errors=0
    local rps p50 p99 non2xx sockerr kb srv_c wrk_c pg_c kern_c other_c unatt_c
    for attempt in $(seq $((1 + NOISY_RETRIES))); do
        rm -f "$out.cpu"
        python3 "$HERE/cpu.py" "$SERVER_PID" "$out.cpu" -- \
            wrk -t"$THREADS" -c"$CONNS" -d"$DURATION" --timeout 10s --latency -s "$HERE/$script" "$BASE$path" -- "$@" \
            >"$out" 2>&1 || fail "wrk failed: $(cat "$out")"
        line=$(grep '^RESULT ' "$out") || fail "no RESULT line in $out"
        rps=$(sed -E 's/.* rps=([^ ]+).*/\1/' <<<"$line")
        p50=$(sed -E 's/.* p50_ms=([^ ]+).*/\1/' <<<"$line")
        p99=$(sed -E 's/.* p99_ms=([^ ]+).*/\1/' <<<"$line")
        non2xx=$(sed -E 's/.* non2xx=([^ ]+).*/\1/' <<<"$line")
        kb=$(awk '{for (i = 1; i <= NF; i++) { split($i, kv, "="); v[kv[1]] = kv[2] } } END { printf "%.1f", v["requests"] ? v["bytes"] / v["requests"] / 1000 : 0 }' <<<"$line")
        sockerr=$(awk '{for (i = 1; i <= NF; i++) if ($i ~ /^(connect_err|read_err|write_err|timeout)=/) { split($i, kv, "="); s += kv[2] } } END { print s + 0 }' <<<"$line")
        [[ "$non2xx" != 0 || "$sockerr" != 0 ]] && any_errors=1
        cpu=$(cat "$out.cpu")
        srv_c=$(sed -E 's/.* server=([^ ]+).*/\1/' <<<"$cpu")
        wrk_c=$(sed -E 's/.* wrk=([^ ]+).*/\1/' <<<"$cpu")
        pg_c=$(sed -E 's/.* postgres=([^ ]+).*/\1/' <<<"$cpu")
        kern_c=$(sed -E 's/.* kernel=([^ ]+).*/\1/' <<<"$cpu")
        other_c=$(sed -E 's/.* other=([^ ]+).*/\1/' <<<"$cpu")
        unatt_c=$(sed -E 's/.* unattributed=([^ ]+).*/\1/' <<<"$cpu")
        awk -v o="$other_c" -v m="$NOISY_CORES" 'BEGIN { exit !(o > m) }' || break
        log "$db / $name: other processes used $other_c cores during the run (busiest: $(sed -E 's/.* other_top=([^ ]+).*/\1/' <<<"$cpu")): the numbers are skewed"
        if ((attempt <= NOISY_RETRIES)); then
            log "$db / $name: measuring again in 10 s (attempt $((attempt + 1)) of $((1 + NOISY_RETRIES)))"
            cp "$out" "$out.noisy-$attempt"
            sleep 10
        else
            NOISY=1
            other_c="$other_c (noisy)"
        fi
    done
    local warm_bad
    warm_bad=$(grep -c 'Non-2xx\|Socket errors' "$OUT/wrk-$db-$slug-warmup.txt" || true)
    local valid=ok
    if [[ "$any_errors" != 0 || "$warm_bad" != 0 ]]; then
        valid=INVALID
        FAILED=1
        log "$db / $name: non-2xx responses or socket errors (last run: $non2xx non-2xx, $sockerr socket errors; warm-up problems: $warm_bad): see $out*"
    fi
    log "$db / $name: $rps req/s, p50 $p50 ms, p99 $p99 ms"
    printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$db" "$name" "$rps" "$p50" "$p99" "$kb" "$non2xx" "$sockerr" "$valid" \
        "$srv_c" "$pg_c" "$wrk_c" "$kern_c" "$other_c" "$unatt_c" >>"$RESULTS"
}

# curl_best DB URL: best of 5 single downloads, ms; appends to $RESULTS.
curl_best() {
    local db=$1 url=$2 best="" times=()
    for _ in 1 2 3 4 5; do
        local r code t size
        r=$(curl -s -o /dev/null -w '%{http_code} %{time_total} %{size_download}' "$url")
        read -r code t size <<<"$r"
        [[ "$code" == 200 ]] || fail "curl $url: HTTP $code"
        t=$(awk -v t="$t" 'BEGIN { printf "%.2f", t * 1000 }')
        times+=("$t")
        if [[ -z "$best" ]] || awk -v a="$t" -v b="$best" 'BEGIN { exit !(a < b) }'; then best=$t; fi
    done
    local verdict
    verdict=$(awk -v b="$best" -v m="$MAP_TARGET_MS" 'BEGIN { print (b <= m) ? "yes" : "NO" }')
    log "$db / single full-map download ($size bytes): ${times[*]} ms; best $best ms (<= $MAP_TARGET_MS ms: $verdict)"
    printf '%s\t%s\t%s\t%s\t%s\t%s\n' "$db" "$best" "${times[*]}" "$size" "$verdict" "$MAP_TARGET_MS" >>"$OUT/curl.tsv"
}

# plan DB: how the store runs the GPS lookup's query (index or scan), one line.
plan() {
    local db=$1 q
    q="SELECT id FROM buildings b WHERE b.lat BETWEEN 34.045 AND 34.055 AND b.lon BETWEEN -118.256 AND -118.244"
    case "$db" in
        sqlite) python3 - "$OUT/sqlite/w.db" "$q" <<'EOF'
import sqlite3, sys
c = sqlite3.connect(sys.argv[1])
print("; ".join(r[-1] for r in c.execute("EXPLAIN QUERY PLAN " + sys.argv[2])))
EOF
        ;;
        postgres) psql "$PG_BASE" -qtA -c "SET search_path = bench" -c "EXPLAIN (COSTS OFF) $q" | sed -n 1p ;;
    esac
}

: >"$OUT/curl.tsv"
: >"$OUT/seed.tsv"
LOAD_BEFORE=$(cut -d' ' -f1-3 /proc/loadavg)
log "load average before the run: $LOAD_BEFORE (anything else busy on the machine skews the numbers)"
for db in $DATABASES; do
    log "=== $db ==="
    start_server "$db"
    log "$db: server pid $SERVER_PID on $BASE; seeding $BUILDINGS buildings and a 100 m x 100 m map"
    python3 "$HERE/seed.py" --port "$PORT" --token "$TOKEN" --office "$ROOT/api/buildings/office.json" \
        --buildings "$BUILDINGS" --state "$OUT/state-$db.env" --ids "$OUT/ids-$db.txt" \
        || fail "seeding $db failed"
    # shellcheck disable=SC1090
    source "$OUT/state-$db.env"
    gps_plan=$(plan "$db" || echo "(plan not available)")
    log "$db: GPS query plan: $gps_plan"
    printf '%s\t%s\t%s\t%s\t%s\t%s\n' "$db" "$SEED_IMPORT_S" "$SEED_MAP_UPLOAD_S" "$MAP_DOWNLOAD_BYTES" "$CENTRE_NEAR_500M" "$gps_plan" >>"$OUT/seed.tsv"

    wrk_run "$db" "GPS lookup" gps.lua "/v1/buildings" "$LAT_MIN" "$LAT_MAX" "$LON_MIN" "$LON_MAX" "$RADIUS_M"
    wrk_run "$db" "POI search" pois.lua "/v1/buildings" "$OUT/ids-$db.txt"
    wrk_run "$db" "full map tiles" tiles.lua "/v1/buildings/$MAP_BUILDING_ID/levels/0/map/tiles?since=0"
    curl_best "$db" "$BASE/v1/buildings/$MAP_BUILDING_ID/levels/0/map/tiles?since=0"

    rss_kb=$(ps -o rss= -p "$SERVER_PID" | tr -d ' ')
    stop_server
    # The log has ANSI colours when written to a file: strip them first.
    sed 's/\x1b\[[0-9;]*m//g' "$OUT/server-$db.log" >"$OUT/server-$db.txt"
    problems=$(grep -Ec '^[^ ]+ +(ERROR|WARN) ' "$OUT/server-$db.txt" || true)
    log "$db: server stopped (RSS at the end ${rss_kb} KiB; $problems ERROR/WARN lines in $OUT/server-$db.txt)"
    if [[ "$problems" != 0 ]]; then FAILED=1; grep -E '^[^ ]+ +(ERROR|WARN) ' "$OUT/server-$db.txt" | head -5 >&2; fi
done

# What was measured: the checkout's commit (BENCH_REVISION overrides, e.g.
# for a copy made with git archive).
if [[ -n "${BENCH_REVISION:-}" ]]; then
    REVISION=$BENCH_REVISION
elif rev=$(git -C "$ROOT" rev-parse --short HEAD 2>/dev/null); then
    REVISION="commit $rev"
    git -C "$ROOT" diff-index --quiet HEAD -- 2>/dev/null || REVISION="$REVISION + uncommitted changes"
else
    REVISION="an unknown revision (not a git checkout)"
fi

# --- (f) the table -------------------------------------------------------
{
    model=$(lscpu | sed -n 's/^Model name:[[:space:]]*//p' | head -1)
    echo "Machine: $(nproc) CPUs ($model), $(free -g | awk '/^Mem:/ { print $2 }') GiB;" \
        "server and wrk share the CPUs. $(wrk --version 2>&1 | head -1 | cut -d' ' -f1-2)," \
        "$THREADS threads, $CONNS connections, $DURATION per endpoint after $WARMUP warm-up." \
        "Server built from $REVISION, run with: --db URL --http 127.0.0.1:PORT ${SERVER_ARGS[*]}; $(date -u +%Y-%m-%d)."
    echo
    echo "| database | endpoint | req/s | p50 ms | p99 ms | kB/response | non-2xx | socket errors | valid |"
    echo "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | --- |"
    while IFS=$'\t' read -r db name rps p50 p99 kb non2xx sockerr valid _; do
        echo "| $db | $name | $rps | $p50 | $p99 | $kb | $non2xx | $sockerr | $valid |"
    done <"$RESULTS"
    echo
    echo "Where the CPU went during each measured run (cores, of $(nproc)): the server, PostgreSQL's processes, wrk, the kernel (threads, interrupts, softirq), other processes (above $NOISY_CORES: noisy), and the rest of the busy time that no process shows:"
    echo
    echo "| database | endpoint | server | postgres | wrk | kernel | other | unattributed |"
    echo "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |"
    while IFS=$'\t' read -r db name _ _ _ _ _ _ _ srv_c pg_c wrk_c kern_c other_c unatt_c; do
        echo "| $db | $name | $srv_c | $pg_c | $wrk_c | $kern_c | $other_c | $unatt_c |"
    done <"$RESULTS"
    echo
    echo "Single full-map download (100 m x 100 m level, since=0), curl time_total, best of 5:"
    echo
    echo "| database | bytes | best ms | all 5 (ms) | <= ${MAP_TARGET_MS} ms |"
    echo "| --- | ---: | ---: | --- | --- |"
    while IFS=$'\t' read -r db best all size verdict _; do
        echo "| $db | $size | $best | $all | $verdict |"
    done <"$OUT/curl.tsv"
    echo
    echo "Seeding: $BUILDINGS buildings + the map building; GPS radius $RADIUS_M m."
    echo
    echo "| database | import s | map upload s | buildings within 500 m of the centre | GPS query plan |"
    echo "| --- | ---: | ---: | ---: | --- |"
    while IFS=$'\t' read -r db imp up _bytes near pl; do
        echo "| $db | $imp | $up | $near | \`$pl\` |"
    done <"$OUT/seed.tsv"
} >"$OUT/results.md"

echo
cat "$OUT/results.md"
echo
log "raw output in $OUT (wrk-*.txt, server-*.log, results.md)"
if [[ "$NOISY" != 0 ]]; then
    log "warning: other processes were busy during some runs (column 'other'): rerun on a quiet machine"
fi
if [[ "$FAILED" != 0 ]]; then
    log "some measurements are INVALID (errors during the run): see above"
    exit 1
fi
