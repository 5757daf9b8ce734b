#include "fringe/acceptance/protocol.h"

#include "fringe/core/error.h"

#include <cmath>
#include <cstdio>

namespace fringe {
namespace {

// Radical inverse of `index` in `base` (the Halton sequence's coordinate), in [0, 1).
double RadicalInverse(int index, int base) {
  double result = 0.0;
  double f = 1.0 / base;
  for (int i = index; i > 0; i /= base, f /= base) result += f * (i % base);
  return result;
}

std::string SizeText(const MeasuringVolume& volume) {
  const Eigen::Vector3d s = volume.Size();
  char buffer[96];
  std::snprintf(buffer, sizeof(buffer), "%.4g x %.4g x %.4g mm", s.x(), s.y(), s.z());
  return buffer;
}

bool InRange(double value, double lo, double hi) { return value >= lo && value <= hi; }

std::string Corner(int i) {
  return std::string("(") + ((i & 1) ? "+x" : "-x") + ", " + ((i & 2) ? "+y" : "-y") + ", " +
         ((i & 4) ? "far" : "near") + ")";
}

}  // namespace

const char* ToString(ArtefactKind kind) {
  switch (kind) {
    case ArtefactKind::kSphere:
      return "sphere";
    case ArtefactKind::kBallBar:
      return "ball-bar";
    case ArtefactKind::kPlane:
      return "plane";
  }
  return "?";
}

bool ProtocolOptions::IsValid(std::string* why) const {
  if (!(sphere_positions >= 0 && sphere_positions <= 100)) {
    return Fail(why,
                "sphere_positions must be in [0, 100], got " + std::to_string(sphere_positions));
  }
  if (!(ball_bar_positions >= 0 && ball_bar_positions <= 7)) {
    return Fail(why,
                "ball_bar_positions must be in [0, 7], got " + std::to_string(ball_bar_positions));
  }
  if (!(plane_positions >= 0 && plane_positions <= 6)) {
    return Fail(why, "plane_positions must be in [0, 6], got " + std::to_string(plane_positions));
  }
  if (sphere_positions + ball_bar_positions + plane_positions == 0) {
    return Fail(why,
                "sphere_positions, ball_bar_positions, plane_positions: all 0, at least one "
                "position is needed");
  }
  const struct {
    const char* name;
    double value, lo, hi;
    bool open_lo;
  } fractions[] = {
      {"sphere_diameter_fraction", sphere_diameter_fraction, 0.1, 0.2, false},
      {"ball_bar_length_fraction", ball_bar_length_fraction, 0.3, 1.0, false},
      {"ball_bar_sphere_diameter_fraction", ball_bar_sphere_diameter_fraction, 0.0, 0.2, true},
      {"plane_length_fraction", plane_length_fraction, 0.5, 1.0, false},
      {"plane_width_fraction", plane_width_fraction, 0.0, 1.0, true},
      {"plane_thickness_fraction", plane_thickness_fraction, 0.0, 0.5, true},
      {"albedo", albedo, 0.0, 1.0, true},
  };
  for (const auto& f : fractions) {
    if (!InRange(f.value, f.lo, f.hi) || (f.open_lo && f.value == f.lo)) {
      char buffer[160];
      std::snprintf(buffer,
                    sizeof(buffer),
                    "%s must be in %s%g, %g], got %g",
                    f.name,
                    f.open_lo ? "(" : "[",
                    f.lo,
                    f.hi,
                    f.value);
      return Fail(why, buffer);
    }
  }
  return true;
}

Eigen::Vector3d ArtefactPosition::Direction() const {
  return centers.size() >= 2 ? (centers[1] - centers[0]).normalized() : Eigen::Vector3d::Zero();
}

double ArtefactPosition::CharacteristicLengthMm() const {
  return kind == ArtefactKind::kSphere ? diameter_mm : length_mm;
}

std::string ArtefactPosition::Label() const {
  return std::string(ToString(kind)) + " " + std::to_string(number);
}

std::vector<Primitive> ArtefactPosition::Primitives(double albedo) const {
  std::vector<Primitive> objects;
  if (kind == ArtefactKind::kPlane) {
    Primitive box;
    box.name = "plate";
    box.kind = PrimitiveKind::kBox;
    const Eigen::Vector3d width_axis = normal.cross(length_axis).normalized();
    box.rotation.col(0) = length_axis;
    box.rotation.col(1) = width_axis;
    box.rotation.col(2) = length_axis.cross(width_axis);
    box.size = Eigen::Vector3d(length_mm, width_mm, thickness_mm);
    box.center = centers[0] - 0.5 * thickness_mm * normal;
    box.albedo = albedo;
    objects.push_back(box);
    return objects;
  }
  for (size_t i = 0; i < centers.size(); ++i) {
    Primitive sphere;
    sphere.name = centers.size() == 1 ? "sphere" : (i == 0 ? "ball_bar_a" : "ball_bar_b");
    sphere.kind = PrimitiveKind::kSphere;
    sphere.center = centers[i];
    sphere.radius = 0.5 * diameter_mm;
    sphere.albedo = albedo;
    objects.push_back(sphere);
  }
  return objects;
}

bool ArtefactPosition::InsideVolume(const MeasuringVolume& volume) const {
  if (kind == ArtefactKind::kPlane) {
    const Eigen::Vector3d width_axis = normal.cross(length_axis).normalized();
    for (int i = 0; i < 4; ++i) {
      const Eigen::Vector3d corner = centers[0] + ((i & 1) ? 0.5 : -0.5) * length_mm * length_axis +
                                     ((i & 2) ? 0.5 : -0.5) * width_mm * width_axis;
      if (!volume.Contains(corner, 1e-9)) return false;
    }
    return true;
  }
  for (const Eigen::Vector3d& c : centers) {
    if (!volume.Contains(c, 1e-9 - 0.5 * diameter_mm)) return false;
  }
  return true;
}

std::vector<ArtefactPosition> MakeProtocol(const MeasuringVolume& volume,
                                           const ProtocolOptions& options) {
  std::string why;
  if (!options.IsValid(&why))
    FRINGE_THROW(InvalidArgumentError) << "protocol: ProtocolOptions: " << why;
  if (!((volume.Size().array() > 0.0).all()))
    FRINGE_THROW(InvalidArgumentError)
        << "protocol: the measuring volume is empty (" << SizeText(volume) << ")";
  const double l0 = volume.Diagonal();
  const Eigen::Vector3d center = volume.Center();
  const Eigen::Vector3d size = volume.Size();
  std::vector<ArtefactPosition> positions;
  const auto add = [&](ArtefactPosition p, const char* option) {
    if (!p.InsideVolume(volume))
      FRINGE_THROW(InvalidArgumentError)
          << p.Label() << ": does not fit in the " << SizeText(volume)
          << " measuring volume (lower " << option << ")";
    positions.push_back(std::move(p));
  };

  // Probing sphere: centre, the 8 corners of the box its centre may take, then Halton points.
  const double sphere_d = options.sphere_diameter_fraction * l0;
  MeasuringVolume inset = volume;
  inset.min.array() += 0.5 * sphere_d;
  inset.max.array() -= 0.5 * sphere_d;
  for (int i = 0; i < options.sphere_positions; ++i) {
    ArtefactPosition p;
    p.kind = ArtefactKind::kSphere;
    p.number = i + 1;
    p.diameter_mm = sphere_d;
    if (i == 0) {
      p.centers = {center};
      p.description = "centre of the volume";
    } else if (i <= 8) {
      p.centers = {inset.Corner(i - 1)};
      p.description = "corner " + Corner(i - 1);
    } else {
      const int k = i - 8;
      const Eigen::Vector3d f(RadicalInverse(k, 2), RadicalInverse(k, 3), RadicalInverse(k, 5));
      p.centers = {inset.min + f.cwiseProduct(inset.Size())};
      p.description = "Halton point " + std::to_string(k);
    }
    add(std::move(p), "sphere_diameter_fraction");
  }

  // Ball bar: the 4 body diagonals, then the diagonals of the central x-y, x-z, y-z sections.
  const double bar_length = options.ball_bar_length_fraction * l0;
  for (int i = 0; i < options.ball_bar_positions; ++i) {
    ArtefactPosition p;
    p.kind = ArtefactKind::kBallBar;
    p.number = i + 1;
    p.diameter_mm = options.ball_bar_sphere_diameter_fraction * l0;
    p.length_mm = bar_length;
    Eigen::Vector3d direction;
    if (i < 4) {
      direction = volume.BodyDiagonal(i);
      p.description = "body diagonal " + Corner(i) + " to " + Corner(7 - i);
    } else if (i == 4) {
      direction = Eigen::Vector3d(size.x(), size.y(), 0.0).normalized();
      p.description = "x-y section diagonal (mid depth)";
    } else if (i == 5) {
      direction = Eigen::Vector3d(size.x(), 0.0, size.z()).normalized();
      p.description = "x-z section diagonal (y = centre)";
    } else {
      direction = Eigen::Vector3d(0.0, size.y(), size.z()).normalized();
      p.description = "y-z section diagonal (x = centre)";
    }
    p.centers = {center - 0.5 * bar_length * direction, center + 0.5 * bar_length * direction};
    add(std::move(p), "ball_bar_length_fraction");
  }

  // Plate: facing the camera (length along x, then y), then along the x-z and y-z diagonals.
  const double plate_length = options.plane_length_fraction * l0;
  for (int i = 0; i < options.plane_positions; ++i) {
    ArtefactPosition p;
    p.kind = ArtefactKind::kPlane;
    p.number = i + 1;
    p.centers = {center};
    p.length_mm = plate_length;
    p.width_mm = options.plane_width_fraction * plate_length;
    p.thickness_mm = options.plane_thickness_fraction * plate_length;
    Eigen::Vector3d width_axis;
    const double sign = (i % 2 == 0) ? 1.0 : -1.0;
    if (i == 0) {
      p.length_axis = Eigen::Vector3d::UnitX();
      width_axis = Eigen::Vector3d::UnitY();
      p.description = "facing the camera, length along x";
    } else if (i == 1) {
      p.length_axis = Eigen::Vector3d::UnitY();
      width_axis = Eigen::Vector3d::UnitX();
      p.description = "facing the camera, length along y";
    } else if (i < 4) {
      p.length_axis = Eigen::Vector3d(sign * size.x(), 0.0, size.z()).normalized();
      width_axis = Eigen::Vector3d::UnitY();
      p.description = std::string("x-z section diagonal, ") + (sign > 0 ? "-x" : "+x") +
                      " near to " + (sign > 0 ? "+x" : "-x") + " far";
    } else {
      p.length_axis = Eigen::Vector3d(0.0, sign * size.y(), size.z()).normalized();
      width_axis = Eigen::Vector3d::UnitX();
      p.description = std::string("y-z section diagonal, ") + (sign > 0 ? "-y" : "+y") +
                      " near to " + (sign > 0 ? "+y" : "-y") + " far";
    }
    p.normal = p.length_axis.cross(width_axis).normalized();
    if (p.normal.z() > 0.0) p.normal = -p.normal;  // the front face looks at the camera
    add(std::move(p), "plane_length_fraction");
  }
  return positions;
}

}  // namespace fringe
