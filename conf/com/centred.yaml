# Centre of mass at the area centroid
name: centred
