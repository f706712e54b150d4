# lasersnap_library(NAME SRCS a.cc b.cc DEPS lib1 lib2)
# One static library per layer, target name lasersnap_<NAME>, public include dir include/.
function(lasersnap_library name)
  cmake_parse_arguments(ARG "" "" "SRCS;DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(lasersnap_${name} STATIC ${ARG_SRCS})
  target_include_directories(lasersnap_${name} PUBLIC ${PROJECT_SOURCE_DIR}/include)
  target_link_libraries(lasersnap_${name} PUBLIC ${ARG_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  target_compile_options(lasersnap_${name} PRIVATE ${LASERSNAP_WARNINGS})
endfunction()

# lasersnap_test(MODULE NAME SRCS a_test.cc DEPS lib [LABELS l])
# CTest name is MODULE/NAME so `ctest -R core/` runs one module (as COLMAP does).
function(lasersnap_test module name)
  cmake_parse_arguments(ARG "" "TIMEOUT" "SRCS;DEPS;LABELS" ${ARGN})
  set(target test_${module}_${name})
  add_executable(${target} ${ARG_SRCS})
  target_link_libraries(${target} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gtest_main)
  target_compile_options(${target} PRIVATE ${LASERSNAP_WARNINGS})
  target_compile_definitions(${target} PRIVATE
      LASERSNAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
      LASERSNAP_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data"
      LASERSNAP_BINARY_DIR="${PROJECT_BINARY_DIR}")
  add_test(NAME ${module}/${name} COMMAND ${target})
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 600)
  endif()
  set_tests_properties(${module}/${name} PROPERTIES TIMEOUT ${ARG_TIMEOUT}
      WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  if(ARG_LABELS)
    set_tests_properties(${module}/${name} PROPERTIES LABELS "${ARG_LABELS}")
  endif()
endfunction()
