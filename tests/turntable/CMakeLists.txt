lasersnap_test(turntable virtual_scan SRCS virtual_scan_test.cc
  DEPS lasersnap_turntable lasersnap_sim lasersnap_io)
lasersnap_test(turntable fabscan SRCS fabscan_test.cc
  DEPS lasersnap_turntable lasersnap_io)
lasersnap_test(turntable calibration SRCS calibration_test.cc
  DEPS lasersnap_turntable lasersnap_sim lasersnap_io)
lasersnap_test(turntable cli SRCS cli_test.cc
  DEPS lasersnap_turntable lasersnap_sim lasersnap_io)
lasersnap_test(turntable frames_line_finder SRCS frames_line_finder_test.cc
  DEPS lasersnap_turntable lasersnap_sim)
lasersnap_test(turntable frames_processing SRCS frames_processing_test.cc
  DEPS lasersnap_turntable lasersnap_sim)
lasersnap_test(turntable calib_fabscan_agreement SRCS calib_fabscan_agreement_test.cc
  DEPS lasersnap_turntable lasersnap_io)
lasersnap_test(turntable calib_refine_virtual SRCS calib_refine_virtual_test.cc
  DEPS lasersnap_turntable lasersnap_sim lasersnap_io)
lasersnap_test(turntable calib_cli SRCS calib_cli_test.cc
  DEPS lasersnap_turntable lasersnap_sim lasersnap_io)
lasersnap_test(turntable refine_lasers_cli SRCS refine_lasers_cli_test.cc
  DEPS lasersnap_turntable lasersnap_sim lasersnap_io)
add_dependencies(test_turntable_refine_lasers_cli lasersnap)
