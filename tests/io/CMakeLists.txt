# io layer tests (issue 2): rig files, atomic writes, mesh export, images.
lasersnap_test(io rig_file SRCS rig_file_test.cc DEPS lasersnap_io)
lasersnap_test(io prototype_rig SRCS prototype_rig_test.cc DEPS lasersnap_io)
