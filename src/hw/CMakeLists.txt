# Placeholder until the layer's issue lands: an empty interface target keeps dependents linking.
add_library(lasersnap_hw INTERFACE)
target_include_directories(lasersnap_hw INTERFACE ${PROJECT_SOURCE_DIR}/include)
