# The installed package: `cmake --install` into a fresh prefix, then a tiny outside project
# (consumer/) finds it with find_package(fringe), compiles against the installed headers and
# links the engine (fringe::pipeline) alone; its binary must not load the simulator's Embree or
# Assimp, and the internal headers must not be installed.
if(FRINGE_BUILD_TESTS)
  add_test(NAME install/find_package_test
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/find_package_test.sh ${PROJECT_BINARY_DIR}
                   ${CMAKE_CURRENT_SOURCE_DIR}/consumer ${CMAKE_COMMAND})
  set_tests_properties(install/find_package_test PROPERTIES TIMEOUT 600)
endif()
