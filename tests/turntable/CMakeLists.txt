lasersnap_test(turntable virtual_scan SRCS virtual_scan_test.cc
  DEPS lasersnap_turntable lasersnap_sim lasersnap_io)
