#!/usr/bin/env bash
# Benchmarks of Skywriter across machines (docs/multihost.md, "Benchmarks"), on one
# machine: two network namespaces joined by a veth pair stand for two hosts. The
# launcher, the world and satellites 0–28 of «ИПМ» run in namespace A; a
# `skywriter-relay daemon` with satellites 29–57 runs in namespace B with private
# /dev/shm and /tmp (`unshare --mount` + tmpfs), so that nothing but the TCP link can
# carry data between them; `skywriter-relay proxy` (in A) sits between the two Zenoh
# endpoints and adds 0, 1 or 10 ms each way (this kernel has no netem).
#
# Per added delay: the 40 h run (with 10 ms: sim.deadline_ms = 100) and from its
# summary.json the round trip p50/p99 of the local and the remote agents, missed
# commands, payload bytes per step both ways (the bridge's counts) and TCP bytes per
# step both ways (the proxy's), wall time, the bridge's and the daemon's peak memory
# and CPU; then a bare Zenoh ping-pong on the same link with the same sizes
# (`skywriter-relay bench-zenoh`). Optionally K interleaved pairs of the all-local
# processes run and the 29/29 run without delay (wall time), and N = 256 (a 16×16 grid
# at 700 m, half on B, 2 h).
#
#   cargo build --release -p launcher -p relay
#   sudo tools/bench_hosts.sh [--out DIR] [--delays "0 1 10"] [--pairs K] [--n256]
#                             [--duration-h H] [--zenoh-steps K] [--trace]
#   sudo tools/bench_hosts.sh --hold D    # set up, print the two commands to time
#                                         # against each other, wait for Ctrl-C
#
# --trace: the bridge and the daemon stamp every sample on its way
# (SKYWRITER_RELAY_TRACE, relay/src/trace.rs) and a table of where each step's time
# goes is printed per split run (DIR/NAME.trace.txt).
#
# Writes DIR/results.json (one object per run or baseline) and prints a table.
# Everything it makes (namespaces, veth, daemon, proxies, the daemon's tmpfs) is
# removed on exit, also on failure or Ctrl-C.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
BIN=${BIN:-$ROOT/target/release}
SKY=$BIN/skywriter
RELAY=$BIN/skywriter-relay
SCEN=$ROOT/scenarios/ipm-350km.toml
OUT=runs/bench-hosts
DELAYS="0 1 10"
PAIRS=0
N256=0
HOLD=""
DURATION=""
ZSTEPS=2000
TRACE=0
while [ $# -gt 0 ]; do
  case $1 in
    --out) OUT=$2; shift 2 ;;
    --delays) DELAYS=$2; shift 2 ;;
    --pairs) PAIRS=$2; shift 2 ;;
    --n256) N256=1; shift ;;
    --hold) HOLD=$2; shift 2 ;;
    --duration-h) DURATION=$2; shift 2 ;;
    --zenoh-steps) ZSTEPS=$2; shift 2 ;;
    --trace) TRACE=1; shift ;;
    *) sed -n '2,/^set -e/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 2 ;;
  esac
done
for b in "$SKY" "$RELAY" "$BIN/skywriter-world" "$BIN/skywriter-agent"; do
  [ -x "$b" ] || { echo "$b missing: cargo build --release -p launcher -p relay" >&2; exit 2; }
done
[ "$(id -u)" = 0 ] || { echo "needs root (network namespaces)" >&2; exit 2; }
mkdir -p "$OUT"
OUT=$(cd "$OUT" && pwd)

TAG=$(( $$ % 100000 ))
NA=skyw${TAG}a
NB=skyw${TAG}b
NET=10.215.$(( $$ % 250 ))
IPA=$NET.1
IPB=$NET.2
PIDS=()

cleanup() {
  set +e
  for p in "${PIDS[@]}"; do kill -TERM "$p" 2>/dev/null; done
  for _ in $(seq 50); do
    alive=0
    for p in "${PIDS[@]}"; do kill -0 "$p" 2>/dev/null && alive=1; done
    [ $alive = 0 ] && break
    sleep 0.1
  done
  for p in "${PIDS[@]}"; do kill -KILL "$p" 2>/dev/null; done
  # Deleting a namespace deletes the veth end in it, and so the pair.
  ip netns del "$NA" 2>/dev/null
  ip netns del "$NB" 2>/dev/null
}
trap cleanup EXIT
trap 'exit 130' INT TERM

ip netns add "$NA"
ip netns add "$NB"
ip link add "$NA" type veth peer name "$NB"
for x in "$NA $IPA" "$NB $IPB"; do
  set -- $x
  ip link set "$1" netns "$1"
  ip -n "$1" addr add "$2/24" dev "$1"
  ip -n "$1" link set dev "$1" up
  ip -n "$1" link set dev lo up
done

# wait_for FILE TEXT PID: until FILE has a line with TEXT (PID must stay alive).
wait_for() {
  for _ in $(seq 600); do
    grep -q -- "$2" "$1" 2>/dev/null && return 0
    kill -0 "$3" 2>/dev/null || { echo "process $3 ended; its log:" >&2; cat "$1" >&2; return 1; }
    sleep 0.1
  done
  echo "no '$2' in $1 within 60 s" >&2
  return 1
}

# stop PID: SIGTERM, wait for it to end.
stop() {
  kill -TERM "$1" 2>/dev/null || true
  wait "$1" 2>/dev/null || true
}

# daemon LOG: a daemon in B (private /dev/shm, /tmp); sets DPID. With TRACE_TO set,
# it stamps its path (relay/src/trace.rs).
daemon() {
  SKYWRITER_RELAY_TRACE=${TRACE_TO:-} ip netns exec "$NB" unshare --mount sh -c \
    "mount -t tmpfs skyw-shm /dev/shm && mount -t tmpfs skyw-tmp /tmp && exec $RELAY daemon --listen tcp/$IPB:7447" \
    2> "$1" &
  DPID=$!
  PIDS+=("$DPID")
  wait_for "$1" "listening on" "$DPID"
}

# proxy LOG DELAY_MS FROM_PORT TO_PORT: the delaying proxy in A; sets PPID_.
proxy() {
  ip netns exec "$NA" "$RELAY" proxy --listen "$IPA:$3" --connect "$IPB:$4" \
    --delay-ms "$2" 2> "$1" &
  PPID_=$!
  PIDS+=("$PPID_")
  wait_for "$1" "delay" "$PPID_"
}

# hosts FILE FIRST LAST
hosts() {
  printf '[[host]]\nname = "b"\nconnect = "tcp/%s:7448"\nsatellites = [%s, %s]\n' \
    "$IPA" "$2" "$3" > "$1"
}

grid256() {
  python3 -c 'print("image.pixels=[" + ",".join(f"[{700*i},{700*j}]" for i in range(16) for j in range(16)) + "]")'
}

RESULTS=$OUT/results.jsonl
: > "$RESULTS"

# collect NAME KIND DELAY DIR [DAEMON_LOG PROXY_LOG]: one line of results.jsonl.
collect() {
  python3 - "$@" >> "$RESULTS" <<'EOF'
import json, re, sys
name, kind, delay, d = sys.argv[1:5]
dlog, plog = (sys.argv[5:7] + [None, None])[:2]
s = json.load(open(f"{d}/summary.json"))
r = {"name": name, "kind": kind, "delay_ms": float(delay), "steps": s["steps"],
     "wall_s": s["wall_s"], "missed_commands": s["missed_commands"],
     "round_trip_us": s["latency_us"], "by_host_us": s.get("round_trip_by_host_us")}
t = open(f"{d}.time").read()
m = lambda k: re.search(k + r": *([0-9.:]+)", t)
r["time_v"] = {"user_s": float(m("User time \\(seconds\\)").group(1)),
               "sys_s": float(m("System time \\(seconds\\)").group(1)),
               "max_rss_kib_largest": int(m("Maximum resident set size \\(kbytes\\)").group(1))}
h = s.get("hosts")
if h:
    l = h["links"][0]
    r["link"] = {k: l[k] for k in ("estimates_bytes_per_step", "commands_in_bytes_per_step",
                                   "commands_in_commands", "commands_in_samples", "estimates_samples",
                                   "dropped")}
    r["bridge"] = h.get("bridge")
if dlog:
    u = [x for x in open(dlog) if "own usage" in x]
    r["daemon"] = json.loads(u[-1].split("own usage ", 1)[1]) if u else None
if plog:
    p = [x for x in open(plog) if "connections" in x]
    if p:
        f = p[-1].split()
        a2b, b2a = int(f[f.index("a→b") + 1]), int(f[f.index("b→a") + 1])
        r["tcp"] = {"a_to_b_bytes": a2b, "b_to_a_bytes": b2a,
                    "a_to_b_per_step": a2b / max(s["steps"], 1),
                    "b_to_a_per_step": b2a / max(s["steps"], 1)}
print(json.dumps(r))
EOF
}

# run_split NAME DELAY FIRST LAST SETS...: one run with satellites FIRST–LAST on B
# behind a proxy adding DELAY ms; a fresh daemon and proxy for it.
run_split() {
  local name=$1 delay=$2 first=$3 last=$4
  shift 4
  local d=$OUT/$name
  rm -rf "$d" "$d.time" "$OUT/trace-$name".*
  TRACE_TO=""
  [ "$TRACE" = 1 ] && TRACE_TO=$OUT/trace-$name
  daemon "$OUT/$name.daemon.log"
  proxy "$OUT/$name.proxy.log" "$delay" 7448 7447
  hosts "$OUT/$name.hosts.toml" "$first" "$last"
  SKYWRITER_RELAY_TRACE=$TRACE_TO ip netns exec "$NA" /usr/bin/time -v -o "$d.time" \
    "$SKY" run "$SCEN" -q --out "$d" --hosts "$OUT/$name.hosts.toml" "$@" 2> "$OUT/$name.err" \
    || { echo "$name failed:" >&2; tail -20 "$OUT/$name.err" >&2; return 1; }
  stop "$DPID"
  stop "$PPID_"
  collect "$name" split "$delay" "$d" "$OUT/$name.daemon.log" "$OUT/$name.proxy.log"
  [ -z "$TRACE_TO" ] || trace_table "$TRACE_TO" | tee "$OUT/$name.trace.txt"
}

# trace_table PREFIX: per step, where the time goes between the world's send of the
# estimates and the bridge's publishing of the host's last command (one host, "b").
trace_table() {
  python3 - "$1" <<'EOF'
import csv, sys
from collections import defaultdict
pre = sys.argv[1]
rd = lambda n: [{k: int(v) for k, v in r.items()} for r in csv.DictReader(open(f"{pre}.{n}.csv"))]
be = {r["step"]: r for r in rd("bridge-est")}
de = {r["step"]: r for r in rd("b-est")}
dc, bc = defaultdict(dict), defaultdict(list)
for r in rd("b-cmd"):
    dc[r["step"]][r["sat"]] = r
for r in rd("bridge-cmd-b"):
    bc[r["step"]].append(r)
steps = sorted(s for s in be if s in de and s in dc and s in bc and s + 1 in be)
marks = defaultdict(list)
for s in steps:
    b, d, t0 = be[s], de[s], be[s]["t_world_send"]
    # The step's last command: the one the bridge published last.
    lb = max(bc[s], key=lambda r: r["t_published"])
    ld = dc[s].get(lb["sat"])
    if ld is None:
        continue
    m = [
        ("world send -> bridge woken", b["t_wake"]),
        ("bridge: sample read", b["t_recv"]),
        ("bridge: rows encoded", b["t_encoded"]),
        ("bridge: put returned", b["t_put"]),
        ("daemon: Zenoh callback", d["t_cb"]),
        ("daemon: its loop has it", d["t_loop"]),
        ("daemon: rows decoded", d["t_decoded"]),
        ("daemon: republished, agents woken", d["t_published"]),
        ("first remote agent has it", min(r["t_agent_recv"] for r in dc[s].values())),
        ("last remote agent has it", max(r["t_agent_recv"] for r in dc[s].values())),
        ("last command: agent sent", ld["t_agent_send"]),
        ("last command: daemon woken", ld["t_wake"]),
        ("last command: daemon read", ld["t_recv"]),
        ("last command: daemon put returned", ld["t_put"]),
        ("last command: bridge callback", lb["t_cb"]),
        ("last command: bridge thread", lb["t_thread"]),
        ("last command: in the world's service", lb["t_published"]),
        ("next step sent (the world)", be[s + 1]["t_world_send"]),
    ]
    prev = t0
    for name, t in m:
        marks[name].append(((t - t0) / 1e3, (t - prev) / 1e3))
        prev = t
def pct(v, q):
    v = sorted(v)
    return v[min(len(v) - 1, int(q * len(v)))]
print(f"{len(steps)} steps; µs since the world's send p50 / p99, and since the line above p50 / p99")
for name, v in marks.items():
    a, b = [x[0] for x in v], [x[1] for x in v]
    print(f"  {name:<40}{pct(a,.5):>8.0f} /{pct(a,.99):>7.0f}   +{pct(b,.5):>7.0f} /{pct(b,.99):>7.0f}")
EOF
}

# run_local NAME SETS...: the all-local processes run, also in namespace A.
run_local() {
  local name=$1
  shift
  local d=$OUT/$name
  rm -rf "$d" "$d.time"
  ip netns exec "$NA" /usr/bin/time -v -o "$d.time" "$SKY" run "$SCEN" -q --out "$d" "$@" \
    2> "$OUT/$name.err" \
    || { echo "$name failed:" >&2; tail -20 "$OUT/$name.err" >&2; return 1; }
  collect "$name" local 0 "$d"
}

# zenoh_baseline DELAY PING_BYTES REPLIES: bare ping-pong on the same link.
zenoh_baseline() {
  local delay=$1 bytes=$2 replies=$3 steps=$ZSTEPS
  [ "$delay" = 0 ] || steps=$(( ZSTEPS / 4 ))
  local log=$OUT/zenoh-d$delay-r$replies
  ip netns exec "$NB" "$RELAY" bench-zenoh --listen "tcp/$IPB:7450" 2> "$log.echo.log" &
  local e=$!
  PIDS+=("$e")
  wait_for "$log.echo.log" "echoing" "$e"
  proxy "$log.proxy.log" "$delay" 7451 7450
  ip netns exec "$NA" "$RELAY" bench-zenoh --connect "tcp/$IPA:7451" --payload "$bytes" \
    --replies "$replies" --pong-bytes 128 --steps "$steps" --warmup 200 --out "$log.json" \
    > /dev/null
  stop "$e"
  stop "$PPID_"
  python3 -c "import json,sys; v=json.load(open('$log.json')); [print(json.dumps({'name':'zenoh-d$delay-r$replies','kind':'zenoh','delay_ms':$delay,**s})) for s in v['series']]" >> "$RESULTS"
}

SETS=()
[ -n "$DURATION" ] && SETS+=(--set "sim.duration_h=$DURATION")

if [ -n "$HOLD" ]; then
  daemon "$OUT/hold.daemon.log"
  proxy "$OUT/hold.proxy.log" "$HOLD" 7448 7447
  hosts "$OUT/hold.hosts.toml" 29 57
  echo "namespaces $NA, $NB; proxy delay $HOLD ms; the two commands:"
  echo "  ip netns exec $NA $SKY run $SCEN -q --out $OUT/hold-split --hosts $OUT/hold.hosts.toml ${SETS[*]}"
  echo "  ip netns exec $NA $SKY run $SCEN -q --out $OUT/hold-local ${SETS[*]}"
  echo "Ctrl-C (or SIGTERM to $$) ends and removes everything."
  wait "$DPID"
  exit 0
fi

for D in $DELAYS; do
  extra=()
  [ "$D" = 10 ] && extra=(--set sim.deadline_ms=100)
  run_split "split-d$D" "$D" 29 57 "${SETS[@]}" "${extra[@]}"
  est=$(python3 -c "import json; print(round(json.loads(open('$RESULTS').readlines()[-1])['link']['estimates_bytes_per_step']))")
  zenoh_baseline "$D" "$est" 1
  zenoh_baseline "$D" "$est" 29
done
for i in $(seq "$PAIRS"); do
  run_local "pair$i-local" "${SETS[@]}"
  run_split "pair$i-split" 0 29 57 "${SETS[@]}"
done
if [ "$N256" = 1 ]; then
  g=$(grid256)
  run_local "n256-local" --set "$g" --set sim.duration_h=2
  run_split "n256-split" 0 128 255 --set "$g" --set sim.duration_h=2
fi

python3 - "$RESULTS" <<'EOF'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
f = lambda x, k: "-" if not x else f"{x[k]:.0f}"
print(f"{'run':<16}{'delay':>6}{'wall s':>8}{'missed':>7}  {'rtt p50/p99 µs local':>22}  {'remote':>14}"
      f"  {'est B/step':>10}{'cmd B/step':>11}{'tcp →/← B/step':>18}")
for r in rows:
    if r["kind"] == "zenoh":
        print(f"{r['name']:<16}{r['delay_ms']:>6.0f}  ping {r['ping_bytes']} B, {r['replies']}×{r['pong_bytes']} B back:"
              f" first {r['first_us']['p50']:.0f}/{r['first_us']['p99']:.0f} µs, last {r['last_us']['p50']:.0f}/{r['last_us']['p99']:.0f} µs")
        continue
    b = r.get("by_host_us") or {}
    loc, rem = b.get("local") or r["round_trip_us"], b.get("b")
    l, t = r.get("link"), r.get("tcp")
    print(f"{r['name']:<16}{r['delay_ms']:>6.0f}{r['wall_s']:>8.1f}{r['missed_commands']:>7}"
          f"  {f(loc,'p50'):>10}/{f(loc,'p99'):<11}  {f(rem,'p50'):>6}/{f(rem,'p99'):<7}"
          f"  {f(l,'estimates_bytes_per_step'):>10}{f(l,'commands_in_bytes_per_step'):>11}"
          f"{(f(t,'a_to_b_per_step') + '/' + f(t,'b_to_a_per_step')) if t else '-':>18}")
EOF
echo "results: $RESULTS"
