# lasersnap-studio: the Qt 5 desktop front end with a VTK 9 viewport (issue 5). It drives the
# library and contains no algorithm. Qt and VTK are found here only; VTK headers are confined to
# mesh_viewport.cc.
find_package(Qt5 5.15 REQUIRED COMPONENTS Core Gui Widgets Concurrent Test)
find_package(VTK 9.1 REQUIRED COMPONENTS
  CommonCore CommonDataModel CommonExecutionModel FiltersCore FiltersHybrid
  GUISupportQt InteractionStyle IOImage RenderingCore RenderingOpenGL2)

# Everything but main() lives in a library so the QtTest tests drive the real window.
add_library(lasersnap_gui STATIC
  gui_progress.cc
  gui_settings.cc
  image_convert.cc
  image_view.cc
  mesh_viewport.cc
  parameters_panel.cc
  reconstruction_job.cc
  svg_icon.cc
  calibration_wizard.cc
  capture_panel.cc
  turntable_job.cc
  turntable_panel.cc
  main_window.cc
  ${PROJECT_SOURCE_DIR}/resources/lasersnap.qrc)
set_target_properties(lasersnap_gui PROPERTIES AUTOMOC ON AUTORCC ON AUTOUIC ON)
target_include_directories(lasersnap_gui PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(lasersnap_gui
  PUBLIC lasersnap_core lasersnap_calib lasersnap_io lasersnap_sim lasersnap_hw lasersnap_turntable
         Qt5::Widgets
         Qt5::Concurrent
  PRIVATE ${VTK_LIBRARIES})
target_compile_options(lasersnap_gui PRIVATE ${LASERSNAP_WARNINGS})
vtk_module_autoinit(TARGETS lasersnap_gui MODULES ${VTK_LIBRARIES})

add_executable(lasersnap-studio main.cc)
set_target_properties(lasersnap-studio PROPERTIES AUTOMOC ON
  RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
target_link_libraries(lasersnap-studio PRIVATE lasersnap_gui)
target_compile_options(lasersnap-studio PRIVATE ${LASERSNAP_WARNINGS})
install(TARGETS lasersnap-studio)
