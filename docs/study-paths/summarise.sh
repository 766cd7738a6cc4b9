#!/bin/bash
# Evaluates every finished seed of each preset below (eval seed = run seed, with path metrics
# and the optimality gap) and prints the table of docs/results.md, "Paths". The runs come from
#   ibcdmp study --preset P --agents ibc --seeds 3 --episodes 500 --jobs 1 --out runs/paths/NAME
# (seeds 1-3) and docs/study-paths/train.sh NAME:SEED (the others), with P = presets/paper.toml
# and docs/study-paths/NAME.toml. An entry NAME:AGENT is AGENT's runs (runs/paths/NAME/runs/AGENT-sS,
# trained with AGENT=... train.sh); NAME alone is IBC-DMP's.
cd "$(dirname "$0")/../.."
B=./target/release/ibcdmp
PRESETS=${PRESETS:-"paper paths-start paths-twin paths-demo16 paths-start-twin paths-noise paths-ceiling paths-reward-scale paths-goal-smooth paths-opt-ebc20:ebc paths-opt-ebc200:ebc paths-opt-ebc200-lr:ebc paths-opt1000-ebc200-lr:ebc paths-opt-ebc1000-lr:ebc paths-opt-ebc50-twin:ebc paths-opt-ebc200-lr-x10:ebc paths-opt-ebc200-lr-x10-twin:ebc paths-opt1000-ebc200-lr-x10:ebc paths-opt-ebc200-lr-wide:ebc paths-robot-dagger2:ebc"}
for c in $PRESETS; do
  name=${c%%:*}; agent=ibc; tag=
  [ "$name" != "$c" ] && agent=${c#*:} && tag=-$agent
  for s in 1 2 3 4 5 6 7 8 9 10; do
    d=runs/paths/$name/runs/$agent-s$s
    [ -f $d/events.jsonl ] || continue
    n=$(grep -c '"l_ar"' $d/events.jsonl)
    out=docs/study-paths/$name$tag-s$s.json
    if [ "$n" -ge 500 ] && [ ! -s $out ]; then $B eval --policy $d --seed $s --json > $out; fi
  done
done
PRESETS="$PRESETS" python3 - <<'PY'
import json,os,statistics as st
print("| preset | seeds | final L_N | test L-AR | collisions | length ratio | highest (m) | paths > 2 cm outside | peak speed (m/s) | optimality gap | fixed goal L-AR | fixed path: length, highest |")
print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
for c in os.environ["PRESETS"].split():
    name, _, agent = c.partition(":")
    tag = f"-{agent}" if agent else ""
    vs=[]; fin=[]
    for s in range(1, 11):
        p=f"docs/study-paths/{name}{tag}-s{s}.json"
        if os.path.exists(p) and os.path.getsize(p)>0:
            vs.append(json.load(open(p)))
            ev=[json.loads(l) for l in open(f"runs/paths/{name}/runs/{agent or 'ibc'}-s{s}/events.jsonl") if '"l_ar"' in l]
            fin.append(ev[-1]["l_ar"])
    if not vs: continue
    m=lambda f: st.mean(f(v) for v in vs)
    lar=[x for v in vs for x in v["l_ar"]]
    far=m(lambda v: sum(1 for q in v["paths"] if q["outside_region"]>0.02))
    fixed_coll=sum(v["fixed"]["collided"] for v in vs)
    print(f"| {name}{' (' + agent.upper() + '-DMP)' if agent else ''} | {len(vs)} | {st.mean(fin):.3f} | {st.mean(lar):.3f} +- {st.pstdev(lar):.3f} | {100*m(lambda v: v['collision_rate']):.1f} % | {m(lambda v: v['paths_mean']['length_ratio']):.2f} | {m(lambda v: v['paths_mean']['highest_point']):.3f} | {far:.0f} % | {m(lambda v: v['paths_mean']['peak_speed']):.2f} | {m(lambda v: v['optimality_gap']['mean']):.3f} | {m(lambda v: v['fixed']['l_ar']):.3f} ({fixed_coll} of {len(vs)} collide) | {m(lambda v: v['fixed_path']['length_ratio']):.2f}, {m(lambda v: v['fixed_path']['highest_point']):.3f} |")
PY
