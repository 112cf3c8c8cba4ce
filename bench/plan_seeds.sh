#!/usr/bin/env bash
# Success over seeds (issue: optimizer): `noe plan` on each case × model × seed with the
# default population and generations, one line per run (feasible, arrival times, misses,
# separation, c1, J, the Hamiltonian after the first arrival, seconds); SELECT=cost for
# --select cost. Usage, from the project root after `cargo build --release`:
#   bench/plan_seeds.sh [SEEDS=10] [CASES="collision-avoidance ..."] [MODELS="simplified ltp"]
set -u
seeds=${1:-10}
cases=${2:-"collision-avoidance passing collision-avoidance-w1000 passing-overtake coordinated-arrival"}
models=${3:-"simplified ltp"}
select=${SELECT:-paper}
bin=./target/release/noe
out=$(mktemp -d)
printf '%-28s %-10s %-5s %-5s %-8s %-18s %-16s %-8s %-9s %-9s %-9s %-7s\n' case model seed exit feasible arrival_s miss min_sep c1 J H_after seconds
for c in $cases; do
  for m in $models; do
    ok=0
    for s in $(seq 1 "$seeds"); do
      d=$out/$c-$m-$s
      $bin plan scenarios/$c.toml --model "$m" --seed "$s" --select "$select" --quiet --out "$d" > /dev/null 2>&1
      code=$?
      python3 - "$d/result.json" "$c" "$m" "$s" "$code" <<'PY'
import json, sys
p, c, m, s, code = sys.argv[1:]
try:
    r = json.load(open(p))
except Exception:
    print(f"{c:<28} {m:<10} {s:<5} {code:<5} no result.json"); sys.exit()
v = r["vehicles"]
arr = ",".join(f'{x["arrival_s"]:.3f}' for x in v)
miss = ",".join(f'{x["miss"]:.3f}' for x in v)
h = r.get("h_after_first_arrival")
h = f"{h:.1e}" if isinstance(h, float) else "-"
print(f'{c:<28} {m:<10} {s:<5} {code:<5} {str(r["feasible"]):<8} {arr:<18} {miss:<16} {r["min_separation"]:<8.2f} {r["c1"]:<9.4f} {r["J"]:<9.4f} {h:<9} {r["seconds"]:<7.2f}')
PY
    done
  done
done
rm -rf "$out"
