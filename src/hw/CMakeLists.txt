# Hardware layer (issues 6 and 7): cameras (libgphoto2, V4L2 webcams, simulated), the raster
# controller and turntable boards over termios serial, simulated devices on pseudo-terminals,
# the capture sequence. No Qt. The firmware state machines in firmware/ are compiled in too.
find_package(PkgConfig REQUIRED)
pkg_check_modules(GPHOTO2 REQUIRED IMPORTED_TARGET libgphoto2)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs videoio)

set(LASERSNAP_FIRMWARE_DIR ${PROJECT_SOURCE_DIR}/firmware)
lasersnap_library(hw
  SRCS
    hw_error.cc
    serial_port.cc
    pty_device.cc
    raster_controller.cc
    camera.cc
    camera_gphoto2.cc
    capture.cc
    turntable_board.cc
    turntable_scan.cc
    ${LASERSNAP_FIRMWARE_DIR}/common/line_protocol.cc
    ${LASERSNAP_FIRMWARE_DIR}/raster_controller/raster_state_machine.cc
    ${LASERSNAP_FIRMWARE_DIR}/turntable_controller/turntable_state_machine.cc
  DEPS lasersnap_core lasersnap_io lasersnap_sim lasersnap_turntable opencv_core opencv_imgproc opencv_imgcodecs
       opencv_videoio Threads::Threads
  PRIVATE_DEPS PkgConfig::GPHOTO2 util)
