# the fringe binary joins the build with the jobs module
if(TARGET fringe::jobs)
  include(${CMAKE_CURRENT_SOURCE_DIR}/cli.cmake)
endif()
