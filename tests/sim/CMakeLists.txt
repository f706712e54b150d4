# sim layer tests (issue 2): analytic scenes, the virtual raster camera, ground-truth evaluation
# and `lasersnap simulate`.
lasersnap_test(sim scene SRCS scene_test.cc DEPS lasersnap_sim)
lasersnap_test(sim render_geometry SRCS render_geometry_test.cc DEPS lasersnap_sim)
lasersnap_test(sim raster_render SRCS raster_render_test.cc DEPS lasersnap_sim opencv_calib3d)
lasersnap_test(sim evaluate SRCS evaluate_test.cc DEPS lasersnap_sim)
lasersnap_test(sim simulate_cli SRCS simulate_cli_test.cc DEPS lasersnap_sim)
