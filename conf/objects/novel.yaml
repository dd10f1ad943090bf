# Novel shapes nobody chose: random simple polygons, convex and concave, drawn
# by a seeded generator (pushaff.objects.novel); shape i depends only on (seed, i).
#   python -m evaluation objects=novel objects.generator.n=30 objects.generator.seed=1 ...
generator:            # pushaff.objects.novel.NovelConfig fields
  n: 30
  seed: ${seed}
  concave: 0.5        # fraction of concave shapes
  area_cm2: [30, 150]
  aspect: [1.0, 1.8]  # stretch of the polygon (test objects: 1.0-1.6)
  vertices: [5, 12]
  min_edge: 0.006     # m: shorter edges, sharper corners, narrow notches are redrawn
  min_angle_deg: 30
  max_radius: 0.085   # m from the centroid: inside the 20 cm perception view
shapes: ${novel_shapes:${.generator}}
