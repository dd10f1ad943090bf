# Object set (docs/design.md §4): outlines in metres, object frame, counter-clockwise.
# The paper's held-out test objects from the MIT Push Dataset (tri1, butter, hex).
shapes:
  tri1:
    outline: [[0.045, 0.045], [-0.0809, 0.045], [0.045, -0.08087]]
    thickness: 0.0127
  butter:
    outline: pushaff/assets/objects/butter.csv
    thickness: 0.0127
  hex:
    outline: [[0.0605, 0.0], [0.03025, 0.05239], [-0.03025, 0.05239], [-0.0605, 0.0], [-0.03025, -0.05239], [0.03025, -0.05239]]
    thickness: 0.0127
