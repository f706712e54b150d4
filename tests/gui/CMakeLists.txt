# GUI tests: QtTest executables run under a real X server (xvfb-run) with real VTK rendering
# through Mesa's software OpenGL (llvmpipe), never Qt's offscreen platform. Screenshots go to
# <build>/screenshots.
find_program(XVFB_RUN xvfb-run)
if(NOT XVFB_RUN)
  message(WARNING "xvfb-run not found: the GUI tests are not registered")
  return()
endif()
find_package(Qt5 5.15 REQUIRED COMPONENTS Test)
find_package(VTK 9.1 REQUIRED COMPONENTS GUISupportQt)

function(lasersnap_gui_test name)
  set(target test_gui_${name})
  add_executable(${target} ${name}_test.cc gui_test_util.h)
  set_target_properties(${target} PROPERTIES AUTOMOC ON)
  target_link_libraries(${target} PRIVATE lasersnap_gui lasersnap_sim lasersnap_io Qt5::Test VTK::GUISupportQt)
  target_compile_options(${target} PRIVATE ${LASERSNAP_WARNINGS})
  target_compile_definitions(${target} PRIVATE
      LASERSNAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
      LASERSNAP_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data"
      LASERSNAP_BINARY_DIR="${PROJECT_BINARY_DIR}")
  add_test(NAME gui/${name}
           COMMAND ${XVFB_RUN} -a -s "-screen 0 1280x1024x24" $<TARGET_FILE:${target}>)
  set_tests_properties(gui/${name} PROPERTIES TIMEOUT 300 LABELS gui
      WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
      ENVIRONMENT "LIBGL_ALWAYS_SOFTWARE=1;QT_QPA_PLATFORM=xcb;GALLIUM_DRIVER=llvmpipe")
endfunction()

lasersnap_gui_test(main_window)
lasersnap_gui_test(calibration_wizard)
# The turntable dock: checks what VTK renders with VTK's own feature-edge filter.
find_package(VTK 9.1 REQUIRED COMPONENTS FiltersCore RenderingCore CommonDataModel)
lasersnap_gui_test(turntable_panel)
target_link_libraries(test_gui_turntable_panel PRIVATE lasersnap_turntable
                      VTK::FiltersCore VTK::RenderingCore VTK::CommonDataModel)
# Their capture dock and turntable dock drive simulated devices on pseudo-terminals (see
# tests/hw/CMakeLists.txt): one at a time with the hw tests that do the same.
set_tests_properties(gui/main_window gui/turntable_panel PROPERTIES RESOURCE_LOCK pseudo_terminals)
