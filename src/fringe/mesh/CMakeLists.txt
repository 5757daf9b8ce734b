# Clouds and meshes of finished scans: organized-map triangulation, outlier removal,
# smoothing, mesh operations, sectioning and mesh files. Above the engine: links Open3D,
# which the engine (phase -> ... -> pipeline) never does.
fringe_add_module(NAME mesh
  SOURCES surface_mesh.cc topology.cc open3d_convert.cc organized.cc outliers.cc
    operations.cc holes.cc section.cc distance.cc render.cc
    smooth.cc smooth_mesh.cc smooth_depth.cc
    mesh_io.cc mesh_io_ply.cc mesh_io_obj.cc mesh_io_stl.cc
  PUBLIC_DEPS fringe::core Eigen3::Eigen opencv_core
  PRIVATE_DEPS Open3D::Open3D TBB::tbb opencv_imgcodecs opencv_imgproc)
fringe_add_test(mesh surface_mesh_test)
fringe_add_test(mesh organized_test)
fringe_add_test(mesh outliers_test)
fringe_add_test(mesh operations_test)
fringe_add_test(mesh section_test)
fringe_add_test(mesh distance_test)
fringe_add_test(mesh render_test opencv_imgcodecs)
fringe_add_test(mesh smooth_test)
fringe_add_test(mesh mesh_io_test opencv_imgcodecs)
if(FRINGE_BUILD_TESTS)
  # Files written here, read back by Open3D's own readers (Debian's python3-open3d).
  add_executable(fringe_mesh_io_sample_writer mesh_io_sample_writer.cc)
  target_link_libraries(fringe_mesh_io_sample_writer PRIVATE fringe::mesh)
  add_test(NAME mesh/mesh_io_open3d_test
           COMMAND bash -c "dir=$(mktemp -d) && $<TARGET_FILE:fringe_mesh_io_sample_writer> \"$dir\" && /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/mesh_io_open3d_test.py \"$dir\"; rc=$?; rm -rf \"$dir\"; exit $rc")
  set_tests_properties(mesh/mesh_io_open3d_test PROPERTIES TIMEOUT 120)
endif()
