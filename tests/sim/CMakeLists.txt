# sim layer tests (issue 2): analytic scenes, the virtual raster camera, ground-truth evaluation
# and `lasersnap simulate`.
lasersnap_test(sim scene SRCS scene_test.cc DEPS lasersnap_sim)
lasersnap_test(sim render_geometry SRCS render_geometry_test.cc DEPS lasersnap_sim)
lasersnap_test(sim raster_render SRCS raster_render_test.cc DEPS lasersnap_sim opencv_calib3d)
lasersnap_test(sim evaluate SRCS evaluate_test.cc DEPS lasersnap_sim)
lasersnap_test(sim simulate_cli SRCS simulate_cli_test.cc DEPS lasersnap_sim)
# GCC 12 at -O3 reports a false -Wrestrict positive inside test_util.h's RunLasersnap
# (string concatenation, GCC bug 105329).
target_compile_options(test_sim_simulate_cli PRIVATE -Wno-restrict)
