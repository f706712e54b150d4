# Placeholder until the layer's issue lands: an empty interface target keeps dependents linking.
add_library(lasersnap_turntable INTERFACE)
target_include_directories(lasersnap_turntable INTERFACE ${PROJECT_SOURCE_DIR}/include)
