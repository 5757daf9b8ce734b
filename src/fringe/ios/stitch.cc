#include "fringe/ios/stitch.h"

#include "fringe/core/error.h"
#include "fringe/core/parallel.h"
#include "fringe/core/timing.h"
#include "fringe/merge/view.h"

#include <Eigen/Eigenvalues>
#include <open3d/pipelines/registration/GlobalOptimization.h>
#include <open3d/pipelines/registration/PoseGraph.h>
#include <open3d/utility/Logging.h>
#include <tbb/combinable.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>
#include <sstream>

namespace fringe {

namespace {

using Matrix6d = Eigen::Matrix<double, 6, 6>;
using Vector6d = Eigen::Matrix<double, 6, 1>;
constexpr double kDeg = std::numbers::pi / 180.0;

std::string Num(double v) { return FormatNumber(v); }

// Products of many rigid motions drift off the rotation group by rounding; back onto it.
Eigen::Isometry3d Rigid(const Eigen::Isometry3d& pose) {
  Eigen::Isometry3d out = pose;
  out.linear() = Eigen::Quaterniond(pose.linear()).normalized().toRotationMatrix();
  return out;
}

// Unit normals of an organized map from central differences over ±2 pixels, turned towards
// the camera; NaN where a neighbour is missing.
cv::Mat MapNormals(const cv::Mat& xyz) {
  cv::Mat normals(xyz.size(), CV_32FC3, cv::Scalar::all(std::numeric_limits<float>::quiet_NaN()));
  constexpr int s = 2;
  ParallelForRows(xyz.rows, [&](int begin, int end) {
    for (int r = std::max(begin, s); r < std::min(end, xyz.rows - s); ++r) {
      const cv::Vec3f* up = xyz.ptr<cv::Vec3f>(r - s);
      const cv::Vec3f* row = xyz.ptr<cv::Vec3f>(r);
      const cv::Vec3f* down = xyz.ptr<cv::Vec3f>(r + s);
      cv::Vec3f* out = normals.ptr<cv::Vec3f>(r);
      for (int c = s; c < xyz.cols - s; ++c) {
        const cv::Vec3f dx = row[c + s] - row[c - s];
        const cv::Vec3f dy = down[c] - up[c];
        cv::Vec3f n = dx.cross(dy);
        const float len = std::sqrt(n.dot(n));
        if (!(len > 0.0f)) continue;  // NaN neighbours fail here
        n *= 1.0f / len;
        if (n.dot(row[c]) > 0.0f) n = -n;
        out[c] = n;
      }
    }
  });
  return normals;
}

// The map averaged over bin × bin pixels (a bin with an invalid pixel, or whose depths spread
// more than 0.1 mm, is invalid) and the camera of that coarser grid: the same field with
// fx, fy / bin and c = (c + 0.5) / bin − 0.5, the same (normalised) distortion. The average of
// a bin's points lies on the coarse pixel's ray to within the surface's curvature over a bin.
cv::Mat BinMap(const cv::Mat& xyz, const cv::Mat& sigma, int bin, cv::Mat* binned_sigma) {
  const int rows = xyz.rows / bin, cols = xyz.cols / bin;
  cv::Mat out(rows, cols, CV_32FC3, cv::Scalar::all(std::numeric_limits<float>::quiet_NaN()));
  if (binned_sigma)
    *binned_sigma = sigma.empty() ? cv::Mat() : cv::Mat(rows, cols, CV_32FC1, cv::Scalar(NAN));
  ParallelForRows(rows, [&](int begin, int end) {
    for (int r = begin; r < end; ++r) {
      for (int c = 0; c < cols; ++c) {
        cv::Vec3f sum(0, 0, 0);
        float zmin = std::numeric_limits<float>::infinity(), zmax = -zmin, s2 = 0.0f;
        bool ok = true;
        for (int i = 0; i < bin && ok; ++i) {
          const cv::Vec3f* row = xyz.ptr<cv::Vec3f>(r * bin + i);
          for (int j = 0; j < bin; ++j) {
            const cv::Vec3f& p = row[c * bin + j];
            if (!(p[2] == p[2])) {
              ok = false;
              break;
            }
            sum += p;
            zmin = std::min(zmin, p[2]);
            zmax = std::max(zmax, p[2]);
            if (!sigma.empty()) {
              const float sg = sigma.at<float>(r * bin + i, c * bin + j);
              s2 += sg * sg;
            }
          }
        }
        if (!ok || zmax - zmin > 0.1f) continue;
        const float n = static_cast<float>(bin * bin);
        out.at<cv::Vec3f>(r, c) = sum * (1.0f / n);
        // The mean of n independent samples: σ / √n.
        if (binned_sigma && !sigma.empty()) binned_sigma->at<float>(r, c) = std::sqrt(s2) / n;
      }
    }
  });
  return out;
}

PinholeModel BinCamera(const PinholeModel& camera, int bin) {
  PinholeModel c = camera;
  c.width = camera.width / bin;
  c.height = camera.height / bin;
  c.K(0, 0) /= bin;
  c.K(0, 1) /= bin;
  c.K(1, 1) /= bin;
  c.K(0, 2) = (camera.K(0, 2) + 0.5) / bin - 0.5;
  c.K(1, 2) = (camera.K(1, 2) + 0.5) / bin - 0.5;
  return c;
}

struct Sample {
  Eigen::Vector3d point;   // patch frame
  Eigen::Vector3d normal;  // patch frame
};

std::vector<Sample> SamplesOf(const cv::Mat& xyz, const cv::Mat& normals, int step) {
  std::vector<Sample> samples;
  for (int r = step / 2; r < xyz.rows; r += step) {
    const cv::Vec3f* p = xyz.ptr<cv::Vec3f>(r);
    const cv::Vec3f* n = normals.ptr<cv::Vec3f>(r);
    for (int c = step / 2; c < xyz.cols; c += step) {
      if (!(p[c][2] == p[c][2]) || !(n[c][2] == n[c][2])) continue;
      samples.push_back(
          {Eigen::Vector3d(p[c][0], p[c][1], p[c][2]), Eigen::Vector3d(n[c][0], n[c][1], n[c][2])});
    }
  }
  return samples;
}

// A keyframe as a registration target: its map and normals in its camera frame.
struct Target {
  const cv::Mat* xyz = nullptr;
  const cv::Mat* normals = nullptr;
  Eigen::Isometry3d world_from_target = Eigen::Isometry3d::Identity();
};

struct Alignment {
  Eigen::Isometry3d world_from_source = Eigen::Isometry3d::Identity();
  int iterations = 0;
  long correspondences = 0;
  double overlap = 0.0;
  double rms_mm = 0.0;
  double sigma_mm = 0.0;  // robust σ of the residuals: 1.4826 · median |r|
  double constraint = 0.0;
  Matrix6d information = Matrix6d::Zero();  // Σ j jᵀ, j = [p × n; n], p in the world frame
};

struct Accumulator {
  Matrix6d jtj = Matrix6d::Zero();
  Vector6d jtr = Vector6d::Zero();
  Matrix6d info = Matrix6d::Zero();
  Eigen::Vector3d sum_point = Eigen::Vector3d::Zero();
  double sum_r2 = 0.0;
  long count = 0;
  std::vector<float> abs_residuals;
};

// Point-to-plane ICP of `samples` (source frame) onto `targets` by projective association,
// from `init` (world_from_source). Each iteration pairs every sample with the pixel of the
// first target (in the given order) that sees it, refuses pairs beyond the gate or with
// incompatible normals, weighs the rest with Tukey's biweight at 4.685 robust σ, and shrinks
// the gate to max(3 σ, min_gate).
Alignment Align(const std::vector<Sample>& samples,
                const std::vector<Target>& targets,
                const PinholeModel& camera,
                const Eigen::Isometry3d& init,
                const StitchOptions& o) {
  Alignment out;
  out.world_from_source = init;
  if (samples.empty() || targets.empty()) return out;
  const double cos_max = std::cos(o.max_normal_angle_deg * kDeg);
  double gate = o.max_correspondence_mm;
  double sigma = gate / 3.0;
  // Rotations about the samples' centroid (conditioning).
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (const Sample& s : samples) centre += s.point;
  centre /= static_cast<double>(samples.size());
  double radius2 = 0.0;
  for (const Sample& s : samples) radius2 += (s.point - centre).squaredNorm();
  const double radius = std::sqrt(radius2 / samples.size());

  std::vector<Eigen::Isometry3d> target_from_world(targets.size());
  for (size_t j = 0; j < targets.size(); ++j) {
    target_from_world[j] = targets[j].world_from_target.inverse();
  }
  const int w = camera.width, h = camera.height;
  Accumulator total;
  for (int iteration = 0; iteration < o.max_iterations; ++iteration) {
    const Eigen::Matrix3d rotation = out.world_from_source.linear();
    const Eigen::Vector3d translation = out.world_from_source.translation();
    const Eigen::Vector3d c_world = rotation * centre + translation;
    tbb::combinable<Accumulator> partial;
    const double gate2 = gate * gate;
    const double tukey = 4.685 * sigma;
    tbb::parallel_for(tbb::blocked_range<size_t>(0, samples.size(), 512),
                      [&](const tbb::blocked_range<size_t>& range) {
                        Accumulator& a = partial.local();
                        for (size_t i = range.begin(); i != range.end(); ++i) {
                          const Eigen::Vector3d x = rotation * samples[i].point + translation;
                          const Eigen::Vector3d nx = rotation * samples[i].normal;
                          for (size_t j = 0; j < targets.size(); ++j) {
                            const Eigen::Vector3d q = target_from_world[j] * x;
                            if (!(q.z() > 0.0)) continue;
                            const Eigen::Vector2d pixel = camera.Project(q);
                            const int u = static_cast<int>(std::lround(pixel.x()));
                            const int v = static_cast<int>(std::lround(pixel.y()));
                            if (u < 0 || v < 0 || u >= w || v >= h) continue;
                            const cv::Vec3f& y = targets[j].xyz->at<cv::Vec3f>(v, u);
                            const cv::Vec3f& n = targets[j].normals->at<cv::Vec3f>(v, u);
                            if (!(y[2] == y[2]) || !(n[2] == n[2])) continue;
                            const Eigen::Matrix3d& rt = targets[j].world_from_target.linear();
                            const Eigen::Vector3d yw =
                                targets[j].world_from_target * Eigen::Vector3d(y[0], y[1], y[2]);
                            const Eigen::Vector3d nw = rt * Eigen::Vector3d(n[0], n[1], n[2]);
                            const Eigen::Vector3d d = x - yw;
                            if (d.squaredNorm() > gate2 || nx.dot(nw) < cos_max) continue;
                            const double r = nw.dot(d);
                            const double u2 = (r / tukey) * (r / tukey);
                            if (u2 >= 1.0) break;
                            const double weight = (1.0 - u2) * (1.0 - u2);
                            Vector6d jac;
                            jac << (x - c_world).cross(nw), nw;
                            a.jtj.noalias() += weight * jac * jac.transpose();
                            a.jtr.noalias() += weight * r * jac;
                            Vector6d info;
                            info << x.cross(nw), nw;
                            a.info.noalias() += info * info.transpose();
                            a.sum_r2 += r * r;
                            a.abs_residuals.push_back(static_cast<float>(std::abs(r)));
                            ++a.count;
                            break;
                          }
                        }
                      });
    Accumulator sum;
    partial.combine_each([&](const Accumulator& a) {
      sum.jtj += a.jtj;
      sum.jtr += a.jtr;
      sum.info += a.info;
      sum.sum_r2 += a.sum_r2;
      sum.count += a.count;
      sum.abs_residuals.insert(
          sum.abs_residuals.end(), a.abs_residuals.begin(), a.abs_residuals.end());
    });
    out.iterations = iteration + 1;
    total = std::move(sum);
    if (total.count < 6) break;
    const Vector6d step = total.jtj.ldlt().solve(-total.jtr);
    if (!step.allFinite()) break;
    const Eigen::Vector3d omega = step.head<3>();
    Eigen::Isometry3d delta = Eigen::Isometry3d::Identity();
    if (omega.norm() > 0.0)
      delta.linear() = Eigen::AngleAxisd(omega.norm(), omega.normalized()).toRotationMatrix();
    delta.translation() = c_world - delta.linear() * c_world + step.tail<3>();
    out.world_from_source = Rigid(delta * out.world_from_source);
    // Robust σ from the median absolute residual; the gate follows it down.
    auto middle = total.abs_residuals.begin() + total.abs_residuals.size() / 2;
    std::nth_element(total.abs_residuals.begin(), middle, total.abs_residuals.end());
    sigma = std::max(1.4826 * static_cast<double>(*middle), 0.25 * o.min_gate_mm);
    gate = std::min(gate, std::max(3.0 * sigma, o.min_gate_mm) + 3.0 * sigma);
    const double moved = omega.norm() * radius + step.tail<3>().norm();
    // Converged when the last step moved the patch by less than 0.1 µm anywhere (a fiftieth
    // of the range noise of one pixel).
    if (moved < 1e-4 && iteration > 1) break;
  }
  out.correspondences = total.count;
  out.overlap = static_cast<double>(total.count) / static_cast<double>(samples.size());
  out.rms_mm = total.count > 0 ? std::sqrt(total.sum_r2 / total.count) : 0.0;
  if (!total.abs_residuals.empty()) {
    auto middle = total.abs_residuals.begin() + total.abs_residuals.size() / 2;
    std::nth_element(total.abs_residuals.begin(), middle, total.abs_residuals.end());
    out.sigma_mm = 1.4826 * static_cast<double>(*middle);
  }
  out.information = total.info;
  if (total.count >= 6) {
    // Conditioning of the pose: rotation scaled to the patch radius, per correspondence.
    Eigen::Matrix<double, 6, 6> scale = Eigen::Matrix<double, 6, 6>::Identity();
    scale.topLeftCorner<3, 3>() /= std::max(radius, 1e-6);
    const Matrix6d normalised = scale * total.jtj * scale;
    const Eigen::SelfAdjointEigenSolver<Matrix6d> eigen(normalised);
    out.constraint =
        eigen.eigenvalues()(5) > 0.0 ? eigen.eigenvalues()(0) / eigen.eigenvalues()(5) : 0.0;
  }
  return out;
}

Eigen::Vector3d ViewDirection(const Eigen::Isometry3d& world_from_cam) {
  return world_from_cam.linear().col(2);
}

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.dot(b), -1.0, 1.0)) / kDeg;
}

}  // namespace

StitchOptions::StitchOptions() {
  tsdf.voxel_mm = 0.06;
  tsdf.truncation_mm = 0.18;
  tsdf.block_resolution = 8;
  tsdf.colors = false;
}

bool StitchOptions::IsValid(std::string* why) const {
  if (sample_step < 1)
    return Fail(why, "sample_step: must be >= 1 (got " + std::to_string(sample_step) + ")");
  const std::pair<const char*, double> positive[] = {
      {"max_correspondence_mm", max_correspondence_mm},
      {"min_gate_mm", min_gate_mm},
      {"max_residual_sigma_mm", max_residual_sigma_mm},
      {"keyframe_distance_mm", keyframe_distance_mm},
      {"keyframe_angle_deg", keyframe_angle_deg},
      {"loop_distance_mm", loop_distance_mm},
      {"loop_angle_deg", loop_angle_deg}};
  for (const auto& [key, value] : positive) {
    if (!(std::isfinite(value) && value > 0.0)) {
      return Fail(why, std::string(key) + ": must be finite and > 0 (got " + Num(value) + ")");
    }
  }
  if (max_iterations < 1) return Fail(why, "max_iterations: must be >= 1");
  if (!(max_normal_angle_deg > 0.0 && max_normal_angle_deg <= 90.0)) {
    return Fail(why,
                "max_normal_angle_deg: must be in (0, 90] (got " + Num(max_normal_angle_deg) + ")");
  }
  if (!(min_overlap > 0.0 && min_overlap <= 1.0)) {
    return Fail(why, "min_overlap: must be in (0, 1] (got " + Num(min_overlap) + ")");
  }
  if (!(min_constraint > 0.0 && min_constraint < 1.0)) {
    return Fail(why, "min_constraint: must be in (0, 1) (got " + Num(min_constraint) + ")");
  }
  if (min_points < 6)
    return Fail(why, "min_points: must be >= 6 (got " + std::to_string(min_points) + ")");
  if (target_keyframes < 1) return Fail(why, "target_keyframes: must be >= 1");
  if (fuse_binning < 1 || fuse_binning > 8) {
    return Fail(why, "fuse_binning: must be in [1, 8] (got " + std::to_string(fuse_binning) + ")");
  }
  if (relocalization_attempts < 0) return Fail(why, "relocalization_attempts: must be >= 0");
  std::string tsdf_why;
  if (!tsdf.IsValid(&tsdf_why)) return Fail(why, "tsdf: " + tsdf_why);
  return true;
}

struct Stitcher::Impl {
  PinholeModel camera;
  StitchOptions options;
  TsdfVolume tsdf;
  std::vector<PatchStatus> history;
  struct Stored {
    int history_index = 0;
    cv::Mat xyz, sigma, normals;  // normals only for keyframes
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    bool keyframe = false;
    int anchor = -1;  // the stored keyframe it moves with in CloseLoops
    bool fused = false;
    Eigen::Vector3d centroid = Eigen::Vector3d::Zero();       // of its points, camera frame
    Eigen::Vector3d Seen() const { return pose * centroid; }  // what it looks at, world frame
  };
  std::vector<Stored> accepted;
  std::vector<int> keyframes;  // indices into `accepted`
  bool closed = false;

  Impl(const PinholeModel& c, const StitchOptions& o) : camera(c), options(o), tsdf(o.tsdf) {}

  // The view the TSDF fuses: the patch binned to fuse_binning (the same every time, so that
  // Remove takes back exactly what Integrate added).
  MergeView ViewOf(const Stored& s) const {
    MergeView view;
    if (options.fuse_binning > 1) {
      view.map.xyz = BinMap(s.xyz, s.sigma, options.fuse_binning, &view.sigma);
      view.camera = BinCamera(camera, options.fuse_binning);
    } else {
      view.map.xyz = s.xyz;
      view.sigma = s.sigma;
      view.camera = camera;
    }
    view.world_from_view = s.pose;
    return view;
  }

  // The keyframes that look at what a patch at `pose` whose points' centroid is `centroid`
  // (camera frame) looks at: nearest by the distance between the centroids seen (views from
  // different sides of a tooth look at the same surface from far-apart centres), with view
  // directions within 75°.
  std::vector<Target> TargetsNear(const Eigen::Isometry3d& pose,
                                  const Eigen::Vector3d& centroid,
                                  int count) const {
    std::vector<std::pair<double, int>> ranked;
    const Eigen::Vector3d seen = pose * centroid, d = ViewDirection(pose);
    for (int k : keyframes) {
      const Stored& s = accepted[k];
      const double angle = AngleDeg(d, ViewDirection(s.pose));
      if (angle > 75.0) continue;
      ranked.push_back({(s.Seen() - seen).norm() + 0.02 * angle, k});
    }
    std::sort(ranked.begin(), ranked.end());
    std::vector<Target> targets;
    for (int i = 0; i < std::min<int>(count, static_cast<int>(ranked.size())); ++i) {
      const Stored& s = accepted[ranked[i].second];
      targets.push_back({&s.xyz, &s.normals, s.pose});
    }
    return targets;
  }

  bool Acceptable(const Alignment& a, std::string* reason) const {
    std::ostringstream why;
    if (a.overlap < options.min_overlap) {
      why << "no overlap with the model: " << static_cast<int>(std::lround(100.0 * a.overlap))
          << " % of the samples found a partner (needs " << std::lround(100.0 * options.min_overlap)
          << " %)";
    } else if (a.sigma_mm > options.max_residual_sigma_mm) {
      why << "does not fit the model: residual σ " << 1000.0 * a.sigma_mm << " µm (max "
          << 1000.0 * options.max_residual_sigma_mm << " µm)";
    } else if (a.constraint < options.min_constraint) {
      why << "too little shape to register: the pose is constrained " << a.constraint << " (needs "
          << options.min_constraint << ")";
    } else {
      return true;
    }
    *reason = why.str();
    return false;
  }

  Eigen::Isometry3d Predict() const {
    if (accepted.empty()) return Eigen::Isometry3d::Identity();
    const Eigen::Isometry3d& last = accepted.back().pose;
    if (accepted.size() < 2) return last;
    // Continue the last motion if the last two were consecutive patches.
    const Stored& a = accepted[accepted.size() - 2];
    const Stored& b = accepted.back();
    if (b.history_index - a.history_index != 1) return last;
    if (history.back().index != b.history_index) return last;  // a rejection since
    return Rigid(last * (a.pose.inverse() * last));
  }

  bool NewKeyframe(const Eigen::Isometry3d& pose) const {
    for (int k : keyframes) {
      const Stored& s = accepted[k];
      if ((s.pose.translation() - pose.translation()).norm() < options.keyframe_distance_mm &&
          AngleDeg(ViewDirection(s.pose), ViewDirection(pose)) < options.keyframe_angle_deg) {
        return false;
      }
    }
    return true;
  }

  int NearestKeyframe(const Eigen::Isometry3d& pose) const {
    int best = -1;
    double best_d = 1e300;
    for (int k : keyframes) {
      const double d = (accepted[k].pose.translation() - pose.translation()).norm() +
                       0.05 * AngleDeg(ViewDirection(accepted[k].pose), ViewDirection(pose));
      if (d < best_d) {
        best_d = d;
        best = k;
      }
    }
    return best;
  }
};

Stitcher::Stitcher(const PinholeModel& camera, const StitchOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) FRINGE_THROW(InvalidArgumentError) << "stitch: " << why;
  if (!camera.IsValid(&why)) FRINGE_THROW(InvalidArgumentError) << "stitch: camera: " << why;
  impl_ = std::make_unique<Impl>(camera, options);
}
Stitcher::~Stitcher() = default;
Stitcher::Stitcher(Stitcher&&) noexcept = default;
Stitcher& Stitcher::operator=(Stitcher&&) noexcept = default;

PatchStatus Stitcher::AddPatch(const OrganizedMap& map,
                               const cv::Mat& sigma,
                               const std::optional<Eigen::Isometry3d>& prior) {
  Impl& m = *impl_;
  const auto start = std::chrono::steady_clock::now();
  CheckOrganizedMap(map, "stitch: patch");
  if (map.xyz.cols != m.camera.width || map.xyz.rows != m.camera.height) {
    FRINGE_THROW(InvalidArgumentError)
        << "stitch: the patch is " << map.xyz.cols << "×" << map.xyz.rows << " but the camera is "
        << m.camera.width << "×" << m.camera.height;
  }
  PatchStatus status;
  status.index = static_cast<int>(m.history.size());
  cv::Mat xyz = map.xyz.clone();
  if (!map.valid.empty())
    xyz.setTo(cv::Scalar::all(std::numeric_limits<float>::quiet_NaN()), map.valid == 0);
  const cv::Mat usable = UsablePixels(map);
  status.points = cv::countNonZero(usable);
  auto reject = [&](const std::string& reason) {
    status.accepted = false;
    status.reason = reason;
    status.register_ms = MillisecondsSince(start);
    m.history.push_back(status);
    return status;
  };
  if (status.points < m.options.min_points) {
    return reject("too few points: " + std::to_string(status.points) + " valid pixels (needs " +
                  std::to_string(m.options.min_points) + ")");
  }
  cv::Mat normals = MapNormals(xyz);
  const std::vector<Sample> samples = SamplesOf(xyz, normals, m.options.sample_step);
  status.samples = static_cast<long>(samples.size());
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const Sample& sample : samples) centroid += sample.point;
  if (!samples.empty()) centroid /= static_cast<double>(samples.size());
  auto record = [&status](const Alignment& a) {
    status.iterations = a.iterations;
    status.correspondences = a.correspondences;
    status.overlap = a.overlap;
    status.rms_mm = a.rms_mm;
    status.residual_sigma_mm = a.sigma_mm;
    status.constraint = a.constraint;
  };
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  if (!m.accepted.empty()) {
    status.predicted = prior ? *prior : m.Predict();
    Alignment a = Align(samples,
                        m.TargetsNear(status.predicted, centroid, m.options.target_keyframes),
                        m.camera,
                        status.predicted,
                        m.options);
    std::string reason;
    bool ok = m.Acceptable(a, &reason);
    if (!ok) {
      // Lost: try again from the last pose moved sideways (the probe moved further than the
      // motion model said, or before it knew a velocity), then from the keyframes' own poses,
      // the most recent first.
      std::vector<Eigen::Isometry3d> starts;
      const Eigen::Isometry3d last = m.accepted.back().pose;
      for (double step : {1.0, 2.0, 3.0}) {
        for (int k = 0; k < 8; ++k) {
          const double a = k * std::numbers::pi / 4.0;
          starts.push_back(last *
                           Eigen::Translation3d(step * std::cos(a), step * std::sin(a), 0.0));
        }
      }
      for (size_t i = 0; i < m.keyframes.size(); ++i) {
        starts.push_back(m.accepted[m.keyframes[m.keyframes.size() - 1 - i]].pose);
      }
      const int attempts =
          std::min<int>(m.options.relocalization_attempts, static_cast<int>(starts.size()));
      for (int i = 0; i < attempts && !ok; ++i) {
        const Eigen::Isometry3d& from = starts[i];
        Alignment b = Align(samples,
                            m.TargetsNear(from, centroid, m.options.target_keyframes),
                            m.camera,
                            from,
                            m.options);
        std::string why;
        if (m.Acceptable(b, &why)) {
          a = b;
          ok = true;
          status.relocalized = true;
        }
      }
      if (!ok) {
        record(a);
        return reject(attempts > 0 ? reason + "; not found again from " + std::to_string(attempts) +
                                         " other starts"
                                   : reason);
      }
    }
    pose = a.world_from_source;
    record(a);
  } else {
    status.overlap = 1.0;
    status.constraint = 1.0;
  }
  status.accepted = true;
  status.world_from_patch = pose;
  status.register_ms = MillisecondsSince(start);

  Impl::Stored stored;
  stored.history_index = status.index;
  stored.xyz = xyz;
  stored.sigma = sigma.empty() ? cv::Mat() : sigma.clone();
  stored.pose = pose;
  stored.centroid = centroid;
  stored.keyframe = m.NewKeyframe(pose);
  if (stored.keyframe) stored.normals = normals;
  status.keyframe = stored.keyframe;
  m.accepted.push_back(std::move(stored));
  if (m.accepted.back().keyframe) m.keyframes.push_back(static_cast<int>(m.accepted.size()) - 1);
  m.accepted.back().anchor = m.NearestKeyframe(pose);
  if (m.options.fuse) {
    const auto t0 = std::chrono::steady_clock::now();
    m.tsdf.Integrate(m.ViewOf(m.accepted.back()));
    m.accepted.back().fused = true;
    status.fuse_ms = MillisecondsSince(t0);
  }
  m.history.push_back(status);
  return status;
}

void Stitcher::RemoveLastPatch() {
  Impl& m = *impl_;
  if (m.accepted.empty()) FRINGE_THROW(InvalidArgumentError) << "stitch: no patch to remove";
  Impl::Stored& last = m.accepted.back();
  if (last.fused) m.tsdf.Remove(m.ViewOf(last));
  if (last.keyframe) m.keyframes.pop_back();
  PatchStatus& status = m.history[last.history_index];
  status.accepted = false;
  status.reason = "removed";
  m.accepted.pop_back();
}

LoopClosureReport Stitcher::CloseLoops(const ProgressCallback& progress) {
  namespace reg = open3d::pipelines::registration;
  Impl& m = *impl_;
  if (m.accepted.empty()) FRINGE_THROW(InvalidArgumentError) << "stitch: no patch accepted";
  LoopClosureReport out;
  const int n = static_cast<int>(m.keyframes.size());
  out.keyframes = n;
  auto t0 = std::chrono::steady_clock::now();
  struct Edge {
    int source, target;  // keyframe numbers
    Eigen::Isometry3d target_from_source;
    Matrix6d information;
    bool loop;
  };
  std::vector<Edge> edges;
  {
    // Pairs: consecutive keyframes (odometry) and every other pair near each other.
    std::vector<std::pair<int, int>> pairs;
    for (int i = 0; i < n; ++i) {
      for (int j = 0; j < i; ++j) {
        const Impl::Stored& a = m.accepted[m.keyframes[i]];
        const Impl::Stored& b = m.accepted[m.keyframes[j]];
        const bool consecutive = j == i - 1;
        if (consecutive ||
            ((a.Seen() - b.Seen()).norm() < m.options.loop_distance_mm &&
             AngleDeg(ViewDirection(a.pose), ViewDirection(b.pose)) < m.options.loop_angle_deg)) {
          pairs.push_back({i, j});
        }
      }
    }
    Progress registering(
        progress, "stitch: register keyframe pairs", static_cast<long>(pairs.size()));
    for (const auto& [i, j] : pairs) {
      const Impl::Stored& a = m.accepted[m.keyframes[i]];
      const Impl::Stored& b = m.accepted[m.keyframes[j]];
      const std::vector<Sample> samples = SamplesOf(a.xyz, a.normals, m.options.sample_step);
      // In b's frame: b is the world, a starts at its relative pose.
      const std::vector<Target> target = {{&b.xyz, &b.normals, Eigen::Isometry3d::Identity()}};
      const Alignment al = Align(samples, target, m.camera, b.pose.inverse() * a.pose, m.options);
      std::string why;
      const bool consecutive = j == i - 1;
      if (m.Acceptable(al, &why)) {
        edges.push_back({i, j, al.world_from_source, al.information, !consecutive});
        (consecutive ? out.odometry_edges : out.loop_edges) += 1;
      } else if (consecutive) {
        // Keep the chain: the relative pose as tracked, weakly weighted.
        edges.push_back({i, j, b.pose.inverse() * a.pose, 1e-3 * Matrix6d::Identity(), false});
        out.odometry_edges += 1;
      }
      registering.Advance();
    }
  }
  out.register_ms = MillisecondsSince(t0);
  t0 = std::chrono::steady_clock::now();
  std::vector<Eigen::Isometry3d> before(n), after(n);
  for (int i = 0; i < n; ++i) before[i] = m.accepted[m.keyframes[i]].pose;
  after = before;
  if (n >= 2 && out.loop_edges > 0) {
    reg::PoseGraph graph;
    for (int i = 0; i < n; ++i) graph.nodes_.emplace_back(before[i].matrix());
    for (const Edge& e : edges) {
      graph.edges_.emplace_back(
          e.source, e.target, e.target_from_source.matrix(), e.information, e.loop, 1.0);
    }
    const auto verbosity = open3d::utility::GetVerbosityLevel();
    open3d::utility::SetVerbosityLevel(open3d::utility::VerbosityLevel::Error);
    reg::GlobalOptimization(
        graph,
        reg::GlobalOptimizationLevenbergMarquardt(),
        reg::GlobalOptimizationConvergenceCriteria(),
        reg::GlobalOptimizationOption(m.options.max_correspondence_mm, 0.25, 1.0, 0));
    open3d::utility::SetVerbosityLevel(verbosity);
    out.pruned_edges = out.loop_edges;
    for (const reg::PoseGraphEdge& g : graph.edges_) out.pruned_edges -= g.uncertain_ ? 1 : 0;
    for (int i = 0; i < n; ++i) after[i] = Rigid(Eigen::Isometry3d(graph.nodes_[i].pose_));
  }
  out.optimize_ms = MillisecondsSince(t0);
  // Every patch moves with its keyframe.
  std::vector<int> number_of(m.accepted.size(), -1);
  for (int i = 0; i < n; ++i) number_of[m.keyframes[i]] = i;
  for (Impl::Stored& s : m.accepted) {
    const int k =
        s.keyframe ? number_of[&s - m.accepted.data()] : (s.anchor >= 0 ? number_of[s.anchor] : -1);
    if (k < 0) continue;
    const Eigen::Isometry3d correction = after[k] * before[k].inverse();
    out.max_correction_mm =
        std::max(out.max_correction_mm, (after[k].translation() - before[k].translation()).norm());
    s.pose = Rigid(correction * s.pose);
    m.history[s.history_index].world_from_patch = s.pose;
  }
  t0 = std::chrono::steady_clock::now();
  {
    Progress fusing(
        progress, "stitch: fuse with the closed poses", static_cast<long>(m.accepted.size()));
    m.tsdf.Reset();
    for (Impl::Stored& s : m.accepted) {
      m.tsdf.Integrate(m.ViewOf(s));
      s.fused = true;
      fusing.Advance();
    }
  }
  out.refuse_ms = MillisecondsSince(t0);
  m.closed = true;
  return out;
}

SurfaceMesh Stitcher::ExtractModel(TsdfReport* report) const {
  Impl& m = *impl_;
  if (!m.options.fuse && m.tsdf.ViewCount() == 0) {
    for (Impl::Stored& s : m.accepted) {
      m.tsdf.Integrate(m.ViewOf(s));
      s.fused = true;
    }
  }
  return m.tsdf.ExtractMesh(report);
}

const std::vector<PatchStatus>& Stitcher::History() const { return impl_->history; }

int Stitcher::AcceptedCount() const { return static_cast<int>(impl_->accepted.size()); }

std::vector<Eigen::Isometry3d> Stitcher::AcceptedPoses(std::vector<int>* indices) const {
  std::vector<Eigen::Isometry3d> poses;
  if (indices) indices->clear();
  for (const Impl::Stored& s : impl_->accepted) {
    poses.push_back(s.pose);
    if (indices) indices->push_back(s.history_index);
  }
  return poses;
}

const StitchOptions& Stitcher::Options() const { return impl_->options; }

}  // namespace fringe
