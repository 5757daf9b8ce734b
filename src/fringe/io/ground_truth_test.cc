#include "fringe/io/ground_truth.h"

#include "fringe/core/error.h"
#include "fringe/core/test_util.h"

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include <cmath>
#include <fstream>
#include <iterator>
#include <limits>
#include <random>

namespace fringe {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr int kRows = 24;
constexpr int kCols = 40;

GroundTruth MakeTruth() {
  auto rng = testing::TestRng();
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  GroundTruth t;
  t.xyz.create(kRows, kCols);
  t.lit_visible.create(kRows, kCols);
  t.object_id.create(kRows, kCols);
  t.normal.create(kRows, kCols);
  t.modulation.create(kRows, kCols);
  t.projector_uv.create(kRows, kCols);
  for (int y = 0; y < kRows; ++y) {
    for (int x = 0; x < kCols; ++x) {
      const bool hit = (x + y) % 7 != 0;
      t.xyz(y, x) =
          hit ? cv::Vec3f(u(rng) * 20, u(rng) * 20, 300 + u(rng)) : cv::Vec3f(kNaN, kNaN, kNaN);
      t.lit_visible(y, x) = hit && x % 5 != 0;
      t.object_id(y, x) = hit ? static_cast<uint16_t>(1 + (x > kCols / 2)) : 0;
      t.normal(y, x) =
          hit ? cv::normalize(cv::Vec3f(u(rng), u(rng), -2)) : cv::Vec3f(kNaN, kNaN, kNaN);
      t.modulation(y, x) = hit ? 60 + 10 * u(rng) : 0.0f;
      t.projector_uv(y, x) =
          hit ? cv::Vec2f(900 + 100 * u(rng), 500 + 50 * u(rng)) : cv::Vec2f(kNaN, kNaN);
    }
  }
  t.noise_sigma_dn = 1.2345678901234567;
  TruthObject plane;
  plane.name = "table";
  plane.kind = "plane";
  plane.center = Eigen::Vector3d(0, 0, 320);
  plane.normal = Eigen::Vector3d(0, -0.1, -1).normalized();
  TruthObject sphere;
  sphere.name = "sphere_a";
  sphere.kind = "sphere";
  sphere.center = Eigen::Vector3d(5.5, -3.25, 301.125);
  sphere.radius = 4.0;
  t.objects = {plane, sphere};
  return t;
}

template <typename T>
int CountMismatches(const cv::Mat_<T>& a, const cv::Mat_<T>& b) {
  EXPECT_EQ(a.size(), b.size());
  if (a.size() != b.size()) return -1;
  const int channels = a.channels();
  int bad = 0;
  for (int y = 0; y < a.rows; ++y) {
    const auto* pa = reinterpret_cast<const typename cv::DataType<T>::channel_type*>(a.ptr(y));
    const auto* pb = reinterpret_cast<const typename cv::DataType<T>::channel_type*>(b.ptr(y));
    for (int i = 0; i < a.cols * channels; ++i) {
      const double va = pa[i], vb = pb[i];
      bad += !(va == vb || (std::isnan(va) && std::isnan(vb)));
    }
  }
  return bad;
}

std::string ReadText(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

void WriteText(const std::filesystem::path& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
}

TEST(GroundTruthTest, RoundTripsEveryMapExactly) {
  const auto dir = testing::TempDir() / "truth";
  const GroundTruth t = MakeTruth();
  WriteGroundTruth(t, dir);
  for (const char* name : {"truth.json",
                           "xyz.tiff",
                           "mask.png",
                           "object_id.png",
                           "normal.tiff",
                           "modulation.tiff",
                           "projector_uv.tiff"}) {
    EXPECT_TRUE(std::filesystem::exists(dir / name)) << name;
  }
  const GroundTruth back = ReadGroundTruth(dir);
  EXPECT_EQ(CountMismatches(back.xyz, t.xyz), 0);
  EXPECT_EQ(CountMismatches(back.lit_visible, t.lit_visible), 0);
  EXPECT_EQ(CountMismatches(back.object_id, t.object_id), 0);
  EXPECT_EQ(CountMismatches(back.normal, t.normal), 0);
  EXPECT_EQ(CountMismatches(back.modulation, t.modulation), 0);
  EXPECT_EQ(CountMismatches(back.projector_uv, t.projector_uv), 0);
  EXPECT_EQ(back.noise_sigma_dn, t.noise_sigma_dn);
  ASSERT_EQ(back.objects.size(), 2u);
  for (size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(back.objects[i].name, t.objects[i].name);
    EXPECT_EQ(back.objects[i].kind, t.objects[i].kind);
    EXPECT_EQ(back.objects[i].center, t.objects[i].center);
    EXPECT_EQ(back.objects[i].radius, t.objects[i].radius);
    EXPECT_EQ(back.objects[i].normal, t.objects[i].normal);
    EXPECT_EQ(back.objects[i].size, t.objects[i].size);
  }
}

TEST(GroundTruthTest, FilesHaveTheDocumentedEncodings) {
  const auto dir = testing::TempDir() / "truth";
  WriteGroundTruth(MakeTruth(), dir);
  const cv::Mat mask = cv::imread((dir / "mask.png").string(), cv::IMREAD_UNCHANGED);
  EXPECT_EQ(mask.type(), CV_8UC1);
  double lo = 0, hi = 0;
  cv::minMaxLoc(mask, &lo, &hi);
  EXPECT_EQ(lo, 0.0);
  EXPECT_EQ(hi, 255.0);  // 255 = lit and visible, viewable as an image
  EXPECT_EQ(cv::imread((dir / "object_id.png").string(), cv::IMREAD_UNCHANGED).type(), CV_16UC1);
  EXPECT_EQ(cv::imread((dir / "modulation.tiff").string(), cv::IMREAD_UNCHANGED).type(), CV_32FC1);
  EXPECT_EQ(cv::imread((dir / "projector_uv.tiff").string(), cv::IMREAD_UNCHANGED).type(),
            CV_32FC3);  // (u, v, 0) on disk
  const auto truth = nlohmann::json::parse(ReadText(dir / "truth.json"));
  EXPECT_EQ(truth["format"], "fringe-truth/1");
  EXPECT_EQ(truth["width"], kCols);
  EXPECT_EQ(truth["files"]["xyz"], "xyz.tiff");
}

TEST(GroundTruthTest, OptionalMapsMayBeAbsent) {
  const auto dir = testing::TempDir() / "truth";
  GroundTruth t = MakeTruth();
  t.normal.release();
  t.projector_uv.release();
  t.objects.clear();
  t.object_id.release();
  WriteGroundTruth(t, dir);
  EXPECT_FALSE(std::filesystem::exists(dir / "normal.tiff"));
  const GroundTruth back = ReadGroundTruth(dir);
  EXPECT_TRUE(back.normal.empty());
  EXPECT_TRUE(back.projector_uv.empty());
  EXPECT_TRUE(back.object_id.empty());
  EXPECT_EQ(CountMismatches(back.modulation, t.modulation), 0);
}

TEST(GroundTruthTest, WriteRejectsInconsistentTruth) {
  const auto dir = testing::TempDir() / "truth";
  GroundTruth t = MakeTruth();
  t.modulation.create(kRows + 1, kCols);
  EXPECT_THROW_MSG(WriteGroundTruth(t, dir),
                   InvalidArgumentError,
                   "WriteGroundTruth: modulation is 40x25, expected 40x24 like xyz");
  t = MakeTruth();
  t.objects[1].kind = "cone";
  EXPECT_THROW_MSG(
      WriteGroundTruth(t, dir), InvalidArgumentError, "objects[1].kind: unknown kind \"cone\"");
  t = MakeTruth();
  t.objects[1].radius = std::nan("");
  EXPECT_THROW_MSG(
      WriteGroundTruth(t, dir), InvalidArgumentError, "objects[1].radius: cannot write nan");
  t = MakeTruth();
  t.xyz.release();
  EXPECT_THROW_MSG(WriteGroundTruth(t, dir), InvalidArgumentError, "xyz is empty");
}

TEST(GroundTruthTest, ReadNamesMissingAndInconsistentFiles) {
  const auto dir = testing::TempDir() / "truth";
  EXPECT_THROW_MSG(ReadGroundTruth(dir), IoError, "truth.json: does not exist");
  WriteGroundTruth(MakeTruth(), dir);
  std::filesystem::remove(dir / "normal.tiff");
  EXPECT_THROW_MSG(ReadGroundTruth(dir), IoError, "normal.tiff: does not exist");

  WriteGroundTruth(MakeTruth(), dir);
  cv::imwrite((dir / "modulation.tiff").string(), cv::Mat(10, 10, CV_32FC1, cv::Scalar(1)));
  EXPECT_THROW_MSG(ReadGroundTruth(dir),
                   FormatError,
                   "modulation.tiff: size 10x10, expected 40x24 (width and height of ");

  WriteGroundTruth(MakeTruth(), dir);
  cv::imwrite((dir / "object_id.png").string(), cv::Mat(kRows, kCols, CV_8UC1, cv::Scalar(1)));
  EXPECT_THROW_MSG(ReadGroundTruth(dir),
                   FormatError,
                   "object_id.png: CV_8UC1 image, expected CV_16UC1 (the 16-bit object id map)");

  WriteGroundTruth(MakeTruth(), dir);
  cv::imwrite((dir / "object_id.png").string(),
              cv::Mat(kRows, kCols, CV_16UC1, cv::Scalar(3)));  // only 2 objects
  EXPECT_THROW_MSG(ReadGroundTruth(dir), FormatError, "object_id.png: object id 3 but ");

  WriteGroundTruth(MakeTruth(), dir);
  auto truth = nlohmann::json::parse(ReadText(dir / "truth.json"));
  truth["objects"][1]["radius"] = 0;
  WriteText(dir / "truth.json", truth.dump());
  EXPECT_THROW_MSG(ReadGroundTruth(dir),
                   FormatError,
                   "truth.json: objects[1].radius: a sphere needs a radius > 0 (got 0)");
  truth["format"] = "fringe-scan/1";
  WriteText(dir / "truth.json", truth.dump());
  EXPECT_THROW_MSG(
      ReadGroundTruth(dir), FormatError, "truth.json: format: expected \"fringe-truth/1\"");
}

// The virtual scanner's extra maps: visibility and shadow masks, the true absolute phase with
// its frequency and axis, and mesh objects.
TEST(GroundTruthTest, VisibilityShadowPhaseAndMeshesRoundTrip) {
  const auto dir = testing::TempDir() / "truth";
  GroundTruth t = MakeTruth();
  t.visible.create(kRows, kCols);
  t.shadow.create(kRows, kCols);
  t.phase.create(kRows, kCols);
  for (int y = 0; y < kRows; ++y) {
    for (int x = 0; x < kCols; ++x) {
      t.visible(y, x) = std::isfinite(t.xyz(y, x)[0]);
      t.shadow(y, x) = t.visible(y, x) && !t.lit_visible(y, x);
      t.phase(y, x) = t.lit_visible(y, x) ? 0.01f * t.projector_uv(y, x)[0] : kNaN;
    }
  }
  t.phase_periods = 64.0;
  t.phase_axis = "y";
  TruthObject mesh;
  mesh.name = "tooth";
  mesh.kind = "mesh";
  mesh.center = Eigen::Vector3d(0, 0, 28);
  mesh.size = Eigen::Vector3d(20, 18, 7.4);
  t.objects.push_back(mesh);
  WriteGroundTruth(t, dir);
  EXPECT_TRUE(std::filesystem::exists(dir / "visible.png"));
  EXPECT_TRUE(std::filesystem::exists(dir / "shadow.png"));
  EXPECT_TRUE(std::filesystem::exists(dir / "phase.tiff"));
  const GroundTruth back = ReadGroundTruth(dir);
  EXPECT_EQ(CountMismatches(back.visible, t.visible), 0);
  EXPECT_EQ(CountMismatches(back.shadow, t.shadow), 0);
  EXPECT_EQ(CountMismatches(back.phase, t.phase), 0);
  EXPECT_EQ(back.phase_periods, 64.0);
  EXPECT_EQ(back.phase_axis, "y");
  ASSERT_EQ(back.objects.size(), 3u);
  EXPECT_EQ(back.objects[2].kind, "mesh");
  EXPECT_EQ(back.objects[2].size, mesh.size);

  t.phase_axis = "z";
  EXPECT_THROW_MSG(WriteGroundTruth(t, dir),
                   InvalidArgumentError,
                   "WriteGroundTruth: phase_axis must be \"x\" or \"y\" (got \"z\")");
  t.phase_axis = "x";
  t.shadow.create(kRows, kCols + 2);
  EXPECT_THROW_MSG(WriteGroundTruth(t, dir),
                   InvalidArgumentError,
                   "WriteGroundTruth: shadow is 42x24, expected 40x24 like xyz");
}

}  // namespace
}  // namespace fringe
