%YAML:1.0
---
image_width: 640
image_height: 480
camera_matrix: !!opencv-matrix
   rows: 1000000
   cols: 1000000
   dt: d
   data: [ 1060., 0., 319.5, 0., 1060., 239.5, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 0., 0., 0., 0., 0. ]
raster:
   baseline_d_mm: 105.
   offset_a_mm: 0.
   elevation_angles_deg: [ 24.0, 23.5, 23.0 ]
laser_plane: [ 0., 0.6, 0.8, -100. ]
turntable:
   axis_point_mm: [ 0., 50., 400. ]
   axis_direction: [ 0., -1., 0. ]
   step_deg: 0.7
