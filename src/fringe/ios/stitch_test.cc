#include "fringe/ios/stitch.h"

#include "fringe/core/error.h"
#include "fringe/core/test_util.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace fringe {
namespace {

using testing::ErrorMessage;

// A bumpy analytic surface z = h(x, y) (world frame, mm): cusps and ridges a few mm high, so
// that every patch constrains all six pose parameters.
double Height(double x, double y) {
  return 2.0 * std::exp(-((x - 1.0) * (x - 1.0) + y * y) / 4.0) +
         1.5 * std::exp(-((x + 3.0) * (x + 3.0) + (y - 1.5) * (y - 1.5)) / 3.0) +
         1.2 * std::exp(-((x - 6.0) * (x - 6.0) + (y + 2.0) * (y + 2.0)) / 5.0) +
         0.5 * std::sin(0.9 * x) * std::cos(0.7 * y) + 0.3 * std::sin(1.7 * y + 0.4 * x);
}

PinholeModel TestCamera() {
  PinholeModel camera;
  camera.width = 160;
  camera.height = 120;
  // ≈ 15 × 11 mm at 20 mm.
  camera.K << 213.0, 0.0, 79.5, 0.0, 213.0, 59.5, 0.0, 0.0, 1.0;
  return camera;
}

// The probe 20 mm above the surface looking down (−z), centred over (x, y), tilted a little.
Eigen::Isometry3d ProbePose(double x, double y, double tilt_deg = 0.0) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() =
      Eigen::AngleAxisd(tilt_deg * M_PI / 180.0, Eigen::Vector3d::UnitY()).toRotationMatrix() *
      Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal();
  pose.translation() = Eigen::Vector3d(x, y, 20.0);
  return pose;
}

// The organized map the probe at world_from_cam sees of `height`, with Gaussian range noise.
OrganizedMap Render(const PinholeModel& camera,
                    const Eigen::Isometry3d& world_from_cam,
                    double noise_mm,
                    uint64_t seed,
                    double (*height)(double, double) = Height) {
  OrganizedMap map;
  map.xyz.create(camera.height, camera.width, CV_32FC3);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, noise_mm);
  const Eigen::Matrix3d k_inv = camera.K.inverse();
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      const Eigen::Vector3d dir_cam = (k_inv * Eigen::Vector3d(u, v, 1.0)).normalized();
      const Eigen::Vector3d o = world_from_cam.translation();
      const Eigen::Vector3d d = world_from_cam.linear() * dir_cam;
      double t = o.z() / -d.z();
      for (int i = 0; i < 60; ++i) {
        const Eigen::Vector3d p = o + t * d;
        t = (o.z() - height(p.x(), p.y())) / -d.z();
      }
      t += noise(rng);
      const Eigen::Vector3d p = t * dir_cam;
      map.xyz.at<cv::Vec3f>(v, u) = cv::Vec3f(p.x(), p.y(), p.z());
    }
  }
  return map;
}

double Flat(double, double) { return 0.0; }

// Pose of patch k relative to patch 0, estimated against true: the error in mm at the patch's
// centre of view (20 mm in front of the camera).
double PoseErrorMm(const Eigen::Isometry3d& estimated, const Eigen::Isometry3d& truth) {
  const Eigen::Vector3d centre(0.0, 0.0, 20.0);
  return (estimated * centre - truth * centre).norm();
}

TEST(StitchTest, SweepTracksTheTruePosesAndFusesTheSurface) {
  const PinholeModel camera = TestCamera();
  Stitcher stitcher(camera);
  std::vector<Eigen::Isometry3d> truth;
  // 0.6 mm per patch with a slow tilt: ≈ 95 % overlap between neighbours.
  for (int k = 0; k < 24; ++k) {
    truth.push_back(ProbePose(-6.0 + 0.6 * k, 0.2 * std::sin(0.3 * k), 3.0 * std::sin(0.2 * k)));
    const PatchStatus s = stitcher.AddPatch(Render(camera, truth.back(), 0.003, k));
    ASSERT_TRUE(s.accepted) << k << ": " << s.reason;
  }
  std::vector<int> indices;
  const std::vector<Eigen::Isometry3d> poses = stitcher.AcceptedPoses(&indices);
  ASSERT_EQ(poses.size(), truth.size());
  double worst = 0.0;
  for (size_t k = 0; k < poses.size(); ++k) {
    worst = std::max(worst, PoseErrorMm(poses[k], truth[0].inverse() * truth[k]));
  }
  // 3 µm range noise over ≈ 1000 samples per patch: each step is known to well under a
  // micrometre; 24 chained steps stay within 5 µm.
  EXPECT_LT(worst, 0.005);
  const LoopClosureReport loops = stitcher.CloseLoops();
  EXPECT_GT(loops.loop_edges, 0);
  const SurfaceMesh model = stitcher.ExtractModel();
  ASSERT_GT(model.vertices.size(), 1000u);
  // Model vertices against the analytic surface (vertical distance ≈ normal distance for
  // slopes < 0.5): the TSDF averages the noise of many patches.
  double sum2 = 0.0;
  for (const Eigen::Vector3f& v : model.vertices) {
    const Eigen::Vector3d w = truth[0] * v.cast<double>();
    const double dz = w.z() - Height(w.x(), w.y());
    sum2 += dz * dz;
  }
  const double rms = std::sqrt(sum2 / model.vertices.size());
  // Below the 3 µm single-patch noise plus the 0.05 mm voxel's marching-cubes error on
  // curvature radii of ≈ 2 mm (≈ voxel²/(8 r) ≈ 0.2 µm) and the border vertices.
  EXPECT_LT(rms, 0.004) << rms;
}

TEST(StitchTest, PatchWithoutOverlapIsRejectedAndTheScanGoesOn) {
  const PinholeModel camera = TestCamera();
  Stitcher stitcher(camera);
  for (int k = 0; k < 4; ++k) {
    ASSERT_TRUE(stitcher.AddPatch(Render(camera, ProbePose(0.6 * k, 0.0), 0.003, k)).accepted);
  }
  // The probe jumped 40 mm away: nothing of the model is in view.
  const PatchStatus far = stitcher.AddPatch(Render(camera, ProbePose(40.0, 30.0), 0.003, 9));
  EXPECT_FALSE(far.accepted);
  // Placed over the model by the motion model, it either finds few partners or fits badly.
  EXPECT_TRUE(far.reason.find("no overlap with the model") == 0 ||
              far.reason.find("does not fit the model") == 0)
      << far.reason;
  EXPECT_NE(far.reason.find("not found again from"), std::string::npos) << far.reason;
  // Back over the model: found again (the motion model was reset by the rejection).
  const PatchStatus back = stitcher.AddPatch(Render(camera, ProbePose(2.4, 0.0), 0.003, 10));
  EXPECT_TRUE(back.accepted) << back.reason;
  EXPECT_EQ(stitcher.AcceptedCount(), 5);
  EXPECT_EQ(stitcher.History().size(), 6u);
}

TEST(StitchTest, LostTrackingIsFoundAgainFromTheKeyframes) {
  const PinholeModel camera = TestCamera();
  Stitcher stitcher(camera);
  std::vector<Eigen::Isometry3d> truth;
  for (int k = 0; k < 6; ++k) {
    truth.push_back(ProbePose(0.8 * k, 0.0));
    ASSERT_TRUE(stitcher.AddPatch(Render(camera, truth.back(), 0.003, k)).accepted);
  }
  // A tracker's prior 3 mm and 8° off: ICP from it fails, the keyframes' poses find it.
  const Eigen::Isometry3d actual = ProbePose(4.4, 0.3);
  Eigen::Isometry3d wrong = truth[0].inverse() * actual;
  wrong.translation() += Eigen::Vector3d(3.0, -1.0, 0.5);
  wrong.linear() =
      wrong.linear() *
      Eigen::AngleAxisd(8.0 * M_PI / 180.0, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const PatchStatus s = stitcher.AddPatch(Render(camera, actual, 0.003, 7), {}, wrong);
  ASSERT_TRUE(s.accepted) << s.reason;
  EXPECT_TRUE(s.relocalized);
  // Relocalised to the same micrometre-level accuracy as tracked patches.
  EXPECT_LT(PoseErrorMm(s.world_from_patch, truth[0].inverse() * actual), 0.003);
}

TEST(StitchTest, FlatPatchHasTooLittleShape) {
  const PinholeModel camera = TestCamera();
  Stitcher stitcher(camera);
  ASSERT_TRUE(stitcher.AddPatch(Render(camera, ProbePose(0.0, 0.0), 0.003, 1, Flat)).accepted);
  const PatchStatus s = stitcher.AddPatch(Render(camera, ProbePose(0.5, 0.0), 0.003, 2, Flat));
  EXPECT_FALSE(s.accepted);
  EXPECT_NE(s.reason.find("too little shape to register"), std::string::npos) << s.reason;
}

TEST(StitchTest, TooFewPointsIsRejected) {
  const PinholeModel camera = TestCamera();
  Stitcher stitcher(camera);
  OrganizedMap empty;
  empty.xyz = cv::Mat(camera.height, camera.width, CV_32FC3, cv::Scalar::all(NAN));
  const PatchStatus s = stitcher.AddPatch(empty);
  EXPECT_FALSE(s.accepted);
  EXPECT_EQ(s.reason, "too few points: 0 valid pixels (needs 500)");
}

TEST(StitchTest, RemoveLastPatchRestoresTheModel) {
  const PinholeModel camera = TestCamera();
  Stitcher stitcher(camera);
  for (int k = 0; k < 3; ++k) {
    ASSERT_TRUE(stitcher.AddPatch(Render(camera, ProbePose(0.7 * k, 0.0), 0.003, k)).accepted);
  }
  const SurfaceMesh before = stitcher.ExtractModel();
  ASSERT_TRUE(stitcher.AddPatch(Render(camera, ProbePose(2.1, 0.4, 5.0), 0.003, 5)).accepted);
  stitcher.RemoveLastPatch();
  const SurfaceMesh after = stitcher.ExtractModel();
  EXPECT_EQ(stitcher.AcceptedCount(), 3);
  EXPECT_EQ(stitcher.History().back().reason, "removed");
  // Weighted means subtracted again: the same surface to float rounding (vertex counts may
  // differ by a few where a voxel's weight returned to ≈ 0).
  ASSERT_NEAR(static_cast<double>(after.vertices.size()),
              static_cast<double>(before.vertices.size()),
              0.001 * before.vertices.size());
  double sum = 0.0;
  const size_t n = std::min(before.vertices.size(), after.vertices.size());
  for (size_t i = 0; i < n; ++i) sum += (before.vertices[i] - after.vertices[i]).norm();
  EXPECT_LT(sum / n, 1e-4);
}

TEST(StitchTest, BadInputThrowsTheExactError) {
  const PinholeModel camera = TestCamera();
  StitchOptions bad;
  bad.min_overlap = 0.0;
  EXPECT_EQ(ErrorMessage([&] { Stitcher s(camera, bad); }),
            "stitch: min_overlap: must be in (0, 1] (got 0)");
  Stitcher stitcher(camera);
  EXPECT_EQ(ErrorMessage([&] { stitcher.RemoveLastPatch(); }), "stitch: no patch to remove");
  EXPECT_EQ(ErrorMessage([&] { stitcher.CloseLoops(); }), "stitch: no patch accepted");
  OrganizedMap small;
  small.xyz = cv::Mat(10, 10, CV_32FC3, cv::Scalar::all(1.0));
  EXPECT_EQ(ErrorMessage([&] { stitcher.AddPatch(small); }),
            "stitch: the patch is 10×10 but the camera is 160×120");
}

}  // namespace
}  // namespace fringe
