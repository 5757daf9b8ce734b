#include "fringe/calib/board.h"

#include "fringe/calib/board_capture.h"
#include "fringe/core/error.h"
#include "fringe/core/test_util.h"
#include "fringe/sim/scene.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

namespace fringe {
namespace {

// The built-in rig at 640 px camera width (fast, same field of view).
Calibration TestRig() { return WithCameraWidth(MakeBuiltInScene("sphere"), 640).calibration; }

TEST(BoardSpecTest, ObjectPointsAndAlbedo) {
  BoardSpec b;
  const auto pts = b.ObjectPoints();
  ASSERT_EQ(static_cast<int>(pts.size()), b.cols * b.rows);
  EXPECT_FLOAT_EQ(pts[1].x, b.pitch_mm);
  EXPECT_FLOAT_EQ(pts[b.cols].y, b.pitch_mm);
  // Squares alternate around a corner; outside the extent there is no board.
  const double e = 0.25 * b.pitch_mm;
  EXPECT_NE(b.Albedo(e, e), b.Albedo(-e, e));
  EXPECT_EQ(b.Albedo(e, e), b.Albedo(-e, -e));
  EXPECT_EQ(b.Albedo(-1e4, 0), 0.0);
  EXPECT_EQ(b.Albedo(-b.pitch_mm - 1, 0), b.light_albedo);  // white margin
}

TEST(BoardSpecTest, InvalidSpecsSayWhy) {
  BoardSpec b;
  std::string why;
  b.cols = 1;
  EXPECT_FALSE(b.IsValid(&why));
  EXPECT_NE(why.find("cols"), std::string::npos);
  b = BoardSpec();
  b.pitch_mm = -1;
  EXPECT_FALSE(b.IsValid(&why));
  EXPECT_NE(why.find("pitch_mm"), std::string::npos);
  EXPECT_THROW_MSG(ParseBoardKind("dots"), InvalidArgumentError, "unknown board kind \"dots\"");
  EXPECT_EQ(ParseCornerRefinement("hilbert"), CornerRefinement::kHilbert);
  EXPECT_THROW_MSG(
      ParseCornerRefinement("harris"), InvalidArgumentError, "unknown corner refinement");
}

TEST(BoardJsonTest, RoundTripAndErrors) {
  const auto dir = testing::TempDir();
  BoardSpec b;
  b.kind = BoardKind::kCircleGrid;
  b.cols = 7;
  b.rows = 5;
  b.pitch_mm = 15;
  b.circle_diameter_mm = 6;
  WriteBoardJson(b, dir / "board.json");
  const BoardSpec r = ReadBoardJson(dir / "board.json");
  EXPECT_EQ(r.kind, b.kind);
  EXPECT_EQ(r.cols, 7);
  EXPECT_EQ(r.rows, 5);
  EXPECT_EQ(r.pitch_mm, 15);
  EXPECT_EQ(r.circle_diameter_mm, 6);
  std::ofstream(dir / "bad.json") << R"({"format": "fringe-board/1", "kind": "hexagons",
      "cols": 9, "rows": 6, "pitch_mm": 10})";
  EXPECT_THROW_MSG(ReadBoardJson(dir / "bad.json"), FormatError, "kind: unknown board kind");
  std::ofstream(dir / "neg.json") << R"({"format": "fringe-board/1", "kind": "checkerboard",
      "cols": 9, "rows": 6, "pitch_mm": -3})";
  EXPECT_THROW_MSG(ReadBoardJson(dir / "neg.json"), FormatError, "pitch_mm: must be finite");
  EXPECT_THROW_MSG(ReadBoardJson(dir / "missing.json"), IoError, "missing.json");
}

TEST(DetectBoardTest, RejectsBadImages) {
  EXPECT_THROW_MSG(DetectBoard(cv::Mat(), BoardSpec()), InvalidArgumentError, "board image");
  EXPECT_THROW_MSG(DetectBoard(cv::Mat(10, 10, CV_32FC1), BoardSpec()),
                   InvalidArgumentError,
                   "CV_8UC1 or CV_16UC1");
}

TEST(DetectBoardTest, NotFoundIsAResult) {
  const BoardDetection d = DetectBoard(cv::Mat(100, 100, CV_8UC1, cv::Scalar(128)), BoardSpec());
  EXPECT_FALSE(d.found);
  EXPECT_NE(d.message.find("corners not found"), std::string::npos);
}

// Corner error against the projected true corners, over several rendered poses at σ = 1 DN.
double CornerRms(CornerRefinement refinement,
                 double* max_error,
                 double noise_sigma_dn = 1.0,
                 bool illumination_gradient = true,
                 double prefilter_sigma_px = BoardDetectionOptions().prefilter_sigma_px) {
  const Calibration rig = TestRig();
  BoardCaptureOptions o;
  o.noise_sigma_dn = noise_sigma_dn;
  o.poses = 4;
  o.patterns.axes = {Axis::kX};
  o.patterns.periods = {1};
  o.patterns.steps = 3;
  const auto poses = MakeBoardPoses(rig, o);
  BoardDetectionOptions d;
  d.refinement = refinement;
  d.illumination_gradient = illumination_gradient;
  d.prefilter_sigma_px = prefilter_sigma_px;
  double sum = 0;
  long n = 0;
  *max_error = 0;
  for (size_t i = 0; i < poses.size(); ++i) {
    const BoardCapture cap = RenderBoardCapture(rig, poses[i], o, static_cast<int>(i));
    const BoardDetection det = DetectBoard(cap.images[0], o.board, d);
    EXPECT_TRUE(det.found) << "pose " << i << ": " << det.message;
    if (!det.found) continue;
    const auto obj = o.board.ObjectPoints();
    for (const cv::Point2f& p : det.points) {
      // Nearest true corner (detection may label the board rotated by 180°).
      double best = 1e9;
      for (const auto& q : obj) {
        const Eigen::Vector3d x = poses[i].R * Eigen::Vector3d(q.x, q.y, q.z) + poses[i].T;
        const Eigen::Vector2d uv = rig.camera.Project(x);
        best = std::min(best, std::hypot(uv.x() - p.x, uv.y() - p.y));
      }
      sum += best * best;
      *max_error = std::max(*max_error, best);
      ++n;
    }
  }
  return std::sqrt(sum / std::max(1L, n));
}

TEST(DetectBoardTest, CornerErrorBelowTenthPixel) {
  double max_subpix = 0, max_sym = 0, max_hilbert = 0;
  const double rms_subpix = CornerRms(CornerRefinement::kSubPix, &max_subpix);
  const double rms_sym = CornerRms(CornerRefinement::kPointSymmetry, &max_sym);
  const double rms_hilbert = CornerRms(CornerRefinement::kHilbert, &max_hilbert);
  std::printf(
      "corner error vs truth (4 poses, sigma 1 DN): cornerSubPix RMS %.4f max %.4f px; "
      "point symmetry RMS %.4f max %.4f px; Hilbert (Riesz) RMS %.4f max %.4f px\n",
      rms_subpix,
      max_subpix,
      rms_sym,
      max_sym,
      rms_hilbert,
      max_hilbert);
  // Noise-free (8-bit quantisation only): what is left is the detector's bias. Without the
  // prefilter the interpolated one-pixel edges lock the estimate towards pixel positions;
  // without the gradient term the projector's light fall-off across the board biases it.
  double max_sym0 = 0, max_plain0 = 0, max_nograd0 = 0;
  const double rms_sym0 = CornerRms(CornerRefinement::kPointSymmetry, &max_sym0, 0.0);
  const double rms_plain0 =
      CornerRms(CornerRefinement::kPointSymmetry, &max_plain0, 0.0, false, 0.0);
  const double rms_nograd0 = CornerRms(CornerRefinement::kPointSymmetry, &max_nograd0, 0.0, false);
  std::printf(
      "point symmetry at sigma 0: RMS %.4f max %.4f px; without prefilter and gradient term "
      "%.4f %.4f px; without the gradient term %.4f %.4f px\n",
      rms_sym0,
      max_sym0,
      rms_plain0,
      max_plain0,
      rms_nograd0,
      max_nograd0);
  // The refinements remove a bias: each must make the fit better, not worse.
  EXPECT_LE(rms_sym0, rms_nograd0);
  EXPECT_LE(rms_nograd0, rms_plain0);
  // Issue target: corner refinement error <= 0.1 px.
  EXPECT_LE(rms_sym, 0.1);
  EXPECT_LE(rms_hilbert, 0.1);
  EXPECT_LE(rms_subpix, 0.1);
}

TEST(DetectBoardTest, CircleGridFound) {
  const Calibration rig = TestRig();
  BoardCaptureOptions o;
  o.board.kind = BoardKind::kCircleGrid;
  o.board.cols = 7;
  o.board.rows = 5;
  o.board.pitch_mm = 14;
  o.board.margin_mm = 10;
  o.poses = 2;
  o.patterns.axes = {Axis::kX};
  o.patterns.periods = {1};
  o.patterns.steps = 3;
  const auto poses = MakeBoardPoses(rig, o);
  const BoardCapture cap = RenderBoardCapture(rig, poses[1], o, 1);
  const BoardDetection det = DetectBoard(cap.images[0], o.board);
  ASSERT_TRUE(det.found) << det.message;
  EXPECT_EQ(det.points.size(), 35u);
}

}  // namespace
}  // namespace fringe
