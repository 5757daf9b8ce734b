# Registration of views: pairwise ICP (Open3D) with pose covariance, landmark alignment,
# global registration (FPFH + RANSAC) without an initial pose.
# Above mesh/; the engine never links it.
fringe_add_module(NAME register
  SOURCES pairwise.cc filtered_icp.cc global.cc multiview.cc
  PUBLIC_DEPS fringe::mesh fringe::core Eigen3::Eigen
  PRIVATE_DEPS Open3D::Open3D)
fringe_add_test(register pairwise_test)
fringe_add_test(register global_test)
fringe_add_test(register multiview_test)
