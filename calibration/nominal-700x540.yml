%YAML:1.0
---
# Nominal camera of the paper (Duan & Zhang 2015: 700x540 px imaging, sec. VI-A; 41 deg horizontal
# sight angle, sec. VII-A), no distortion; fx = fy = 350 / tan(20.5 deg). Used by the digital simulation.
# Made with CameraModel::from_hfov(700, 540, 41.0).save_opencv(..); read with cv::FileStorage.
image_width: 700
image_height: 540
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 9.3611752287438833e+02, 0., 3.4950000000000000e+02, 0.,
       9.3611752287438833e+02, 2.6950000000000000e+02, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 5
   cols: 1
   dt: d
   data: [ 0., 0., 0., 0., 0. ]
