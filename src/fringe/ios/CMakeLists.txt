# The intraoral-scanner layer: real-time stitching of patches (ICP against the growing model,
# TSDF fusion, loop closure) and the dental evaluation. Above register/ and merge/; it never
# links the simulator.
fringe_add_module(NAME ios
  SOURCES stitch.cc
  PUBLIC_DEPS fringe::merge fringe::mesh fringe::geometry fringe::core Eigen3::Eigen opencv_core
  PRIVATE_DEPS Open3D::Open3D TBB::tbb)
fringe_add_test(ios stitch_test)
