# Hardware layer tests: firmware state machines on the host, serial protocols on real
# pseudo-terminals, the real libgphoto2 with no camera, the simulated capture path.
lasersnap_test(hw raster_state_machine SRCS raster_state_machine_test.cc DEPS lasersnap_hw)
lasersnap_test(hw turntable_state_machine SRCS turntable_state_machine_test.cc DEPS lasersnap_hw)
lasersnap_test(hw raster_protocol SRCS raster_protocol_test.cc DEPS lasersnap_hw TIMEOUT 120)
lasersnap_test(hw gphoto2 SRCS gphoto2_test.cc DEPS lasersnap_hw TIMEOUT 120)

# The firmware for the Arduino Uno, built with Debian's gcc-avr + avr-libc when present.
find_program(AVR_GXX avr-g++)
find_program(MAKE_PROGRAM NAMES make gmake)
if(AVR_GXX AND MAKE_PROGRAM)
  add_test(NAME hw/firmware_avr
           COMMAND ${MAKE_PROGRAM} -C ${PROJECT_SOURCE_DIR}/firmware -B
                   BUILD=${PROJECT_BINARY_DIR}/firmware all)
  set_tests_properties(hw/firmware_avr PROPERTIES TIMEOUT 300)
endif()
lasersnap_test(hw capture SRCS capture_test.cc DEPS lasersnap_hw lasersnap_sim lasersnap_io
               TIMEOUT 300)
lasersnap_test(hw turntable_board SRCS turntable_board_test.cc DEPS lasersnap_hw TIMEOUT 120)
lasersnap_test(hw scan_turntable SRCS scan_turntable_test.cc
               DEPS lasersnap_hw lasersnap_sim lasersnap_io lasersnap_turntable TIMEOUT 600)

# These tests put simulated controllers and boards on pseudo-terminals. A test that unplugs a
# device closes the pty master while the client still holds the slave and its flock, and the
# kernel may hand the same /dev/pts number to a test running alongside, which then finds the port
# "busy" (seen once: hw/scan_turntable next to hw/capture under ASan, ctest -j2). One at a time.
set_tests_properties(hw/raster_protocol hw/capture hw/turntable_board hw/scan_turntable
                     PROPERTIES RESOURCE_LOCK pseudo_terminals)
