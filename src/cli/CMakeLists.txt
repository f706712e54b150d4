add_executable(lasersnap
  main.cc
  args.cc
  cli_progress.cc
  cmd_reconstruct.cc
  cmd_simulate.cc
  cmd_calibrate_camera.cc
  cmd_calibrate_raster.cc
  cmd_turntable.cc
  cmd_calibrate_turntable.cc
  cmd_import_fabscan.cc
  cmd_capture.cc
  cmd_scan_turntable.cc
  cmd_refine_lasers.cc)
target_link_libraries(lasersnap PRIVATE
  lasersnap_core lasersnap_calib lasersnap_io lasersnap_sim lasersnap_turntable lasersnap_hw)
target_compile_options(lasersnap PRIVATE ${LASERSNAP_WARNINGS})
set_target_properties(lasersnap PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
install(TARGETS lasersnap)
