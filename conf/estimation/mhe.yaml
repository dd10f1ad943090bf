# Moving-horizon estimation (pushaff.estimation.mhe): after every push c, l, mu are re-fitted
# to all pushes so far (the substep rollout predicting each observed pose from the one
# before), from the previous solution and the best of a COM grid inside the outline, with
# outlier pushes gated out and the COM kept inside. The pose: the rollout's prediction
# corrected by the observation. The same observations as estimation=ekf.
_target_: pushaff.agent.build.mhe_estimator
name: mhe
mhe:                    # the one place these defaults are written
  _target_: pushaff.estimation.mhe.MHEConfig
  window: 30            # pushes in the fit
  l0: null              # prior l; null: the shape's uniform-pressure value about its origin
  mu0: 0.4
  prior_com: 0.03       # m: weak prior (standard deviations) about c = 0, l0, mu0
  prior_l: 0.02
  prior_mu: 0.5
  r_pos: 0.002          # observation noise (perception=cnn: perception's pos_std, rot_std_deg)
  r_rot_deg: 1.0
  q_pos: 0.001          # model error of a push's pose prediction (docs/results/robustness.md)
  q_rot_deg: 1.5
  gate: 16.3            # chi-square, 3 dof, 99.9 %: a push beyond it is dropped from the fit
  grid: 48              # COM candidates inside the outline (global start of each fit)
  max_nfev: 20
  substep: 0.005
  model_tolerance: 0.0002
  seed: ${seed}
