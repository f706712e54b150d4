lasersnap_test(turntable virtual_scan SRCS virtual_scan_test.cc
  DEPS lasersnap_turntable lasersnap_sim lasersnap_io)
lasersnap_test(turntable fabscan SRCS fabscan_test.cc
  DEPS lasersnap_turntable lasersnap_io)
lasersnap_test(turntable calibration SRCS calibration_test.cc
  DEPS lasersnap_turntable lasersnap_sim lasersnap_io)
lasersnap_test(turntable cli SRCS cli_test.cc
  DEPS lasersnap_turntable lasersnap_sim lasersnap_io)
