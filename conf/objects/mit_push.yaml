# Object set (docs/design.md §4): the eleven objects of the MIT Push Dataset (Yu et al.
# 2016), in the data's object (Vicon marker) frame, from ../shared/data/mit_push_objects/
# (shapes.json, butter_outline.csv). Outlines in metres, counter-clockwise. The ellipses
# are sampled at 256 points evenly spaced in the parametric angle, starting on +x (within
# 0.004 mm of the true curve). The marker frame is not the centroid: compute the COM from
# the outline. `mass` (kg) is the dataset's shape table where it gives one; the solid
# aluminium objects have a uniform mass distribution.
# Read real pushes of these objects with pushaff.data.mitpush (docs/results/real_pushes.md).
shapes:
  tri1:
    outline: pushaff/assets/objects/tri1.csv
    thickness: 0.0127
  tri2:
    outline: pushaff/assets/objects/tri2.csv
    thickness: 0.0127
  tri3:
    outline: pushaff/assets/objects/tri3.csv
    thickness: 0.0127
  rect1:
    outline: pushaff/assets/objects/rect1.csv
    thickness: 0.0127
    mass: 0.8374
  rect2:
    outline: pushaff/assets/objects/rect2.csv
    thickness: 0.0127
  rect3:
    outline: pushaff/assets/objects/rect3.csv
    thickness: 0.0127
  hex:
    outline: pushaff/assets/objects/hex.csv
    thickness: 0.0127
    mass: 0.9827
  ellip1:
    outline: pushaff/assets/objects/ellip1.csv
    thickness: 0.0127
    mass: 0.8937
  ellip2:
    outline: pushaff/assets/objects/ellip2.csv
    thickness: 0.0127
  ellip3:
    outline: pushaff/assets/objects/ellip3.csv
    thickness: 0.0127
  butter:
    outline: pushaff/assets/objects/butter.csv
    thickness: 0.0127
    mass: 1.1974
