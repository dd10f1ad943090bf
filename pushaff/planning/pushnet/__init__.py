"""Push-Net (Li, Lee, Hsu, RSS 2018), re-implemented as the learned baseline:
top-down centred masks (`images`), the push sampler (`sampler`), the network (`net`) and
the planner `planner=pushnet` (`planner`). See docs/guide/pushnet.md."""
