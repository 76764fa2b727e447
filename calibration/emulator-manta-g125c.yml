%YAML:1.0
---
# The lens of the emulated rig camera (`aar-hil screen-camera`): an AVT Manta G-125C
# (Sony ICX445, 1292x964 pixels of 3.75 um) behind an 8 mm lens, so fx = fy = 8 / 0.00375
# = 2133.3 px (33.7 x 25.5 deg field of view). The principal point is a few pixels off
# centre and the distortion barrel-shaped (about 18 px at the image corners), as an
# uncalibrated real lens would be; these numbers are the emulator's assumption, the
# truth its calibration tests must recover (docs/rig-procedure.md).
image_width: 1292
image_height: 964
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 2133.3333, 0., 652.3, 0., 2133.3333, 478.9, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 5
   cols: 1
   dt: d
   data: [ -0.18, 0.12, 0.0005, -0.0003, 0. ]
