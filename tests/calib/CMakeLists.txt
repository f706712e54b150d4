lasersnap_test(calib camera_calibration SRCS camera_calibration_test.cc
  DEPS lasersnap_calib lasersnap_sim)
lasersnap_test(calib raster_calibration SRCS raster_calibration_test.cc
  DEPS lasersnap_calib lasersnap_sim)
