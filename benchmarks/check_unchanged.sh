#!/usr/bin/env bash
# The demo-scale check set of evaluations in one checkout, for `python -m evaluation.compare`
# against another's: a change meant to leave results alone must give the same trials.
#   benchmarks/check_unchanged.sh CHECKOUT OUT_DIR        (then, from a checkout:)
#   python -m evaluation.compare OUT_DIR_OF_BASE OUT_DIR_OF_NOW
set -euo pipefail
checkout=$(cd "$1" && pwd); out=$2
py=${PYTHON:-python}
mkdir -p "$out"
run() {  # name, overrides...
  local name=$1; shift
  (cd "$checkout" && PYTHONPATH="$checkout" OMP_NUM_THREADS=1 "$py" -m evaluation scale=demo \
     progress=false "$@" "hydra.run.dir=$out/$name" > "$out/$name.log" 2>&1)
}
run ana_k3_ekf rig=analytic task=mixed contacts=3 estimation=ekf
run ana_k10_butter rig=analytic planner=ana contacts=10 'only=[butter]' task=mixed trials=20
run ana_k3_random_com rig=analytic task=mixed contacts=3 estimation=ekf com=random
run lrn_k3 rig=analytic planner=lrn contacts=3
run geo_rotation rig=analytic planner=geo task=rotation
run sim_full_k3 rig=sim estimation=ekf contacts=3 task=mixed trials=3
run sim_full_k10 rig=sim estimation=ekf contacts=10 task=mixed trials=3
run sim_lrn rig=sim planner=lrn estimation=ekf trials=3
# every estimator, planner and rig beside the set above
run rdn_analytic rig=analytic planner=rdn contacts=3 trials=2
run direct_analytic rig=analytic planner=ana_direct contacts=3 trials=2
run lrn_direct_analytic rig=analytic planner=lrn_direct contacts=3 trials=2
run fixed_com_analytic rig=analytic estimation=fixed_com contacts=3 trials=2
run mhe_best_sim rig=sim estimation=mhe stop_sd=2 contacts=3 task=mixed trials=2
run perceived_pushnet_sim rig=sim planner=pushnet estimation=perceived goal=large trials=2
run tracker_sim_real rig=sim_real estimation=tracker objects=real_rig task=real_rig trials=2
run mhe_sim_real rig=sim_real estimation=mhe stop_sd=2 objects=real_rig task=real_rig goal_frame=start trials=2
run hardware_sim rig=hardware_sim estimation=ekf contacts=3 task=real_rig 'only=[butter]' trials=2
