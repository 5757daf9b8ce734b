# the fringe binary joins the build with the pipeline module
if(TARGET fringe::pipeline)
  include(${CMAKE_CURRENT_SOURCE_DIR}/cli.cmake)
endif()
