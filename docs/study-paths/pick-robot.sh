#!/bin/bash
# Picks the shipped robot policy among the robot study's ten seeds
# (ibcdmp study --preset robot --agents ebc --seeds 10 --episodes 500 --jobs 2 --out runs/robot)
# on validation scenes no policy is tested on (seed 1000, 200 episodes): the fewest
# collisions, then the best L-AR. Prints one line per seed and the pick.
cd "$(dirname "$0")/../.."
B=${BIN:-./target/release/ibcdmp}
for s in 1 2 3 4 5 6 7 8 9 10; do
  d=runs/robot/runs/ebc-s$s
  [ -f $d/policy.json ] || continue
  $B eval --policy $d --seed 1000 --episodes 200 --gap-scenes 0 --json |
    python3 -c "import json,sys; v=json.load(sys.stdin); print($s, v['collision_rate'], v['l_ar_mean'])"
done | sort -k2,2n -k3,3nr | awk '{printf "seed %s: collisions %.1f %%, L-AR %.3f\n", $1, 100*$2, $3} NR==1 {pick=$1} END {print "pick: seed " pick}'
