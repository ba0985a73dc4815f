%YAML 1.2
---
image_width: 640
image_height: 480
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 612.5, 0., 318.25, 0., 610.75, 241.5, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ -0.28149999999999997, 0.071199999999999999,
       0.00040999999999999999, -0.00036999999999999999,
       -0.0088999999999999999 ]
