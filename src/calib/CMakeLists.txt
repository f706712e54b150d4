# Placeholder until the layer's issue lands: an empty interface target keeps dependents linking.
add_library(lasersnap_calib INTERFACE)
target_include_directories(lasersnap_calib INTERFACE ${PROJECT_SOURCE_DIR}/include)
