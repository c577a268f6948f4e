# Galileo, Table 1 of Longuski (1984)
name: galileo
Ix: 2985.0
Iy: 2729.0
Iz: 4183.0
Mx: -1.253
My: -1.494
Mz: 13.5
wx0: 0.0
wy0: 0.0
wz0: 0.33
