# Clouds and meshes of finished scans: organized-map triangulation, outlier removal,
# smoothing, mesh operations, sectioning and mesh files. Above the engine: links Open3D,
# which the engine (phase -> ... -> pipeline) never does.
fringe_add_module(NAME mesh
  SOURCES surface_mesh.cc topology.cc open3d_convert.cc organized.cc outliers.cc
    operations.cc holes.cc section.cc
    smooth.cc smooth_mesh.cc smooth_depth.cc
  PUBLIC_DEPS fringe::core Eigen3::Eigen opencv_core
  PRIVATE_DEPS Open3D::Open3D TBB::tbb)
fringe_add_test(mesh surface_mesh_test)
fringe_add_test(mesh organized_test)
fringe_add_test(mesh outliers_test)
fringe_add_test(mesh operations_test)
fringe_add_test(mesh section_test)
fringe_add_test(mesh smooth_test)
