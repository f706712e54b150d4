# io layer tests (issue 2): rig files, atomic writes, mesh export, images.
lasersnap_test(io rig_file SRCS rig_file_test.cc DEPS lasersnap_io)
lasersnap_test(io prototype_rig SRCS prototype_rig_test.cc DEPS lasersnap_io)
lasersnap_test(io mesh_io SRCS mesh_io_test.cc DEPS lasersnap_io opencv_calib3d)
lasersnap_test(io image_io SRCS image_io_test.cc DEPS lasersnap_io)
# The second reader of the export round trips (issue 2): VTK, in this one test only.
find_package(VTK REQUIRED COMPONENTS IOGeometry IOPLY CommonCore CommonDataModel)
lasersnap_test(io mesh_vtk SRCS mesh_vtk_test.cc
  DEPS lasersnap_io opencv_calib3d VTK::IOGeometry VTK::IOPLY VTK::CommonCore VTK::CommonDataModel)
