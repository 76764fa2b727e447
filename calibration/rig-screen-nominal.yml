%YAML:1.0
---
# Nominal screen homography, not a measurement: the camera of
# manta-g125c-8mm-nominal.yml square-on 1.0 m in front of the centre of a 24-inch
# 16:9 monitor (0.5313 m wide) on which FlightGear's window fills 1920x1080
# pixels [assumption: the rig's placement]. H = K [r1 r2 t] P with R = I,
# t = (0, 0, 1.0) m and P the screen's pixels on its plane (docs/rig-chain.md);
# no `views` key: fitted to no image. Replace it with `aar-hil calibrate-screen`
# on the rig (calibration/README.md).
# s [u v 1]' = camera_from_screen [x y 1]', (x, y) FlightGear screen pixels,
# (u, v) undistorted camera pixels of the camera model.
screen_width: 1920
screen_height: 1080
camera_width: 1292
camera_height: 964
camera_from_screen: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 0.59034716381236141, 0, 79.061896322039274, 0, 0.59034716381236141, 163.00770512323101, 0, 0, 1 ]
screen_from_camera: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1.6939185301444837, 0, -133.92441120826433, 0, 1.6939185301444837, -276.1217722645689, 0, 0, 1 ]
rms_px: 0.
