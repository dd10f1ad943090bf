# The pusher tip's radius (m, the MIT Push Dataset's; pushaff.objects.params.PUSHER_RADIUS):
# the one value the rigs, the planner, the estimators and datagen read, as
# ${planning.pusher_radius}; composed by eval.yaml, replay.yaml and datagen.yaml.
planning:
  pusher_radius: 0.0047
