# Object set (docs/design.md §4) of the paper's real-robot experiments, on rig=sim_real:
# tri1 and butter (MIT Push Dataset, uniform) and an Omnipush-like weighted object.
# Optional mass keys (pushaff.objects.shape): `mass` kg of the body (uniform over the outline
# minus the hollows), `weights` point masses [x, y, kg] (object frame, inside the outline),
# `hollows` outlines without material. The COM follows from them (the com group's
# centred = this COM); with rig.realism.pressure on, so does the pressure under the object.
shapes:
  tri1:
    outline: [[0.045, 0.045], [-0.0809, 0.045], [0.045, -0.08087]]
    thickness: 0.0127
  butter:
    outline: pushaff/assets/objects/butter.csv
    thickness: 0.0127
  # Omnipush-like (Bauza et al. 2019): a 7 cm square core with four modular sides
  # (concave arc, convex arc, triangle, tab), 10.5 x 9 cm; two extra 60 g weights in the
  # +x+y corner and a hollow module pocket move the COM 18.7 mm from the centroid
  # (0.22 kg in all). Its pressure (l = 23.8 mm about the COM) is 32 % below the
  # uniform-pressure l the model assumes (34.8 mm).
  omnipush:
    outline: pushaff/assets/objects/omnipush_w.csv
    thickness: 0.0127
    mass: 0.10
    weights: [[0.031, 0.026, 0.06], [0.024, 0.031, 0.06]]
    hollows: [[[-0.03, -0.012], [-0.012, -0.012], [-0.012, 0.004], [-0.03, 0.004]]]
