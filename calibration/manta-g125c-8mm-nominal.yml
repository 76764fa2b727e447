%YAML:1.0
---
# Nominal model of the rig's camera, not a calibration: an AVT Manta G-125C
# (Sony ICX445, 1292x964 pixels of 3.75 um, Allied Vision's data sheet) behind
# an 8 mm lens [assumption: the rig's lens], no distortion:
# fx = fy = 8 mm / 3.75 um = 2133.33 px, principal point at the image centre.
# Replace it with `aar-hil calibrate` of the camera as mounted (calibration/README.md).
image_width: 1292
image_height: 964
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 2133.3333333333335, 0, 645.5, 0, 2133.3333333333335, 481.5, 0, 0, 1 ]
distortion_coefficients: !!opencv-matrix
   rows: 5
   cols: 1
   dt: d
   data: [ 0., 0., 0., 0., 0. ]
