lasersnap_test(cli reconstruct SRCS reconstruct_cli_test.cc
               DEPS lasersnap_core lasersnap_io lasersnap_sim)
add_dependencies(test_cli_reconstruct lasersnap)
