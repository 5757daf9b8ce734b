#include "fringe/sim/tracer.h"

#include "fringe/core/error.h"

#include <embree3/rtcore.h>

#include <cmath>
#include <limits>

namespace fringe {
namespace {

// Nearest-hit of a ray with triangle (a, b, c) in double (Möller–Trumbore), without the
// inside test: used to refine Embree's single-precision hit on the triangle it reported.
// Returns t and the barycentrics (b1, b2) of b and c.
void RefineTriangle(const Eigen::Vector3d& o,
                    const Eigen::Vector3d& d,
                    const Eigen::Vector3d& a,
                    const Eigen::Vector3d& b,
                    const Eigen::Vector3d& c,
                    double* t,
                    double* b1,
                    double* b2) {
  const Eigen::Vector3d e1 = b - a, e2 = c - a;
  const Eigen::Vector3d p = d.cross(e2);
  const double det = e1.dot(p);
  if (det == 0.0) return;  // keep Embree's values
  const double inv = 1.0 / det;
  const Eigen::Vector3d s = o - a;
  const Eigen::Vector3d q = s.cross(e1);
  *b1 = s.dot(p) * inv;
  *b2 = d.dot(q) * inv;
  *t = e2.dot(q) * inv;
}

}  // namespace

struct SceneTracer::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  std::vector<Primitive> primitives;  // analytic objects
  std::vector<int> primitive_index;   // object index of each analytic object
  // Per Embree geometry id: object index and world-space data for the refinement.
  struct MeshData {
    int object = -1;
    std::vector<Eigen::Vector3d> vertices;  // world, mm (from the float vertices)
    std::vector<Eigen::Vector3i> triangles;
    std::vector<Eigen::Vector3d> normals;  // world, unit; empty = flat
    std::vector<Eigen::Vector2f> uvs;
  };
  std::vector<MeshData> meshes;

  ~Impl() {
    if (scene != nullptr) rtcReleaseScene(scene);
    if (device != nullptr) rtcReleaseDevice(device);
  }
};

SceneTracer::SceneTracer(std::span<const Primitive> objects) : impl_(std::make_unique<Impl>()) {
  for (size_t i = 0; i < objects.size(); ++i) {
    std::string why;
    FRINGE_CHECK(objects[i].IsValid(&why))
        << "objects[" << i << "] (" << objects[i].name << "): " << why;
    if (objects[i].kind != PrimitiveKind::kMesh) {
      impl_->primitives.push_back(objects[i]);
      impl_->primitive_index.push_back(static_cast<int>(i));
    }
  }
  bool any_mesh = false;
  for (const Primitive& p : objects) any_mesh = any_mesh || p.kind == PrimitiveKind::kMesh;
  if (!any_mesh) return;

  impl_->device = rtcNewDevice("threads=0");
  if (impl_->device == nullptr) FRINGE_THROW(Error) << "Embree: cannot create a device";
  impl_->scene = rtcNewScene(impl_->device);
  rtcSetSceneBuildQuality(impl_->scene, RTC_BUILD_QUALITY_HIGH);
  for (size_t i = 0; i < objects.size(); ++i) {
    const Primitive& p = objects[i];
    if (p.kind != PrimitiveKind::kMesh) continue;
    const TriangleMesh& mesh = *p.mesh;
    Impl::MeshData data;
    data.object = static_cast<int>(i);
    data.vertices.reserve(mesh.vertices.size());
    for (const Eigen::Vector3f& v : mesh.vertices) {
      const Eigen::Vector3d w = p.center + p.rotation * (p.scale * v.cast<double>());
      // Exact (double) world vertices for the refinement; Embree's float copy only finds the
      // triangle, so hits lie on the mesh as defined by its object-frame vertices and pose.
      data.vertices.push_back(w);
    }
    data.triangles = mesh.triangles;
    for (const Eigen::Vector3f& n : mesh.normals) {
      data.normals.push_back((p.rotation * n.cast<double>()).normalized());
    }
    data.uvs = mesh.uvs;

    RTCGeometry geom = rtcNewGeometry(impl_->device, RTC_GEOMETRY_TYPE_TRIANGLE);
    float* vb = static_cast<float*>(rtcSetNewGeometryBuffer(geom,
                                                            RTC_BUFFER_TYPE_VERTEX,
                                                            0,
                                                            RTC_FORMAT_FLOAT3,
                                                            3 * sizeof(float),
                                                            data.vertices.size()));
    for (size_t k = 0; k < data.vertices.size(); ++k) {
      vb[3 * k + 0] = static_cast<float>(data.vertices[k].x());
      vb[3 * k + 1] = static_cast<float>(data.vertices[k].y());
      vb[3 * k + 2] = static_cast<float>(data.vertices[k].z());
    }
    unsigned* ib = static_cast<unsigned*>(rtcSetNewGeometryBuffer(geom,
                                                                  RTC_BUFFER_TYPE_INDEX,
                                                                  0,
                                                                  RTC_FORMAT_UINT3,
                                                                  3 * sizeof(unsigned),
                                                                  data.triangles.size()));
    for (size_t k = 0; k < data.triangles.size(); ++k) {
      for (int c = 0; c < 3; ++c) ib[3 * k + c] = static_cast<unsigned>(data.triangles[k][c]);
    }
    rtcCommitGeometry(geom);
    const unsigned id = rtcAttachGeometry(impl_->scene, geom);
    rtcReleaseGeometry(geom);
    if (id >= impl_->meshes.size()) impl_->meshes.resize(id + 1);
    triangle_count_ += static_cast<long>(data.triangles.size());
    impl_->meshes[id] = std::move(data);
  }
  rtcCommitScene(impl_->scene);
  if (rtcGetDeviceError(impl_->device) != RTC_ERROR_NONE) {
    FRINGE_THROW(Error) << "Embree: building the scene failed";
  }
}

SceneTracer::~SceneTracer() = default;

bool SceneTracer::Intersect(const Eigen::Vector3d& origin,
                            const Eigen::Vector3d& direction,
                            double t_min,
                            double t_max,
                            RayHit* hit) const {
  bool any = false;
  RayHit candidate;
  for (size_t i = 0; i < impl_->primitives.size(); ++i) {
    if (IntersectRay(impl_->primitives[i], origin, direction, t_min, t_max, &candidate)) {
      t_max = candidate.t;
      candidate.object = impl_->primitive_index[i];
      candidate.triangle = -1;
      candidate.texcoord = PlanarTexcoord(impl_->primitives[i], candidate.point);
      *hit = candidate;
      any = true;
    }
  }
  if (impl_->scene == nullptr) return any;
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRayHit rh;
  rh.ray.org_x = static_cast<float>(origin.x());
  rh.ray.org_y = static_cast<float>(origin.y());
  rh.ray.org_z = static_cast<float>(origin.z());
  rh.ray.dir_x = static_cast<float>(direction.x());
  rh.ray.dir_y = static_cast<float>(direction.y());
  rh.ray.dir_z = static_cast<float>(direction.z());
  rh.ray.tnear = static_cast<float>(t_min);
  rh.ray.tfar =
      std::isfinite(t_max) ? static_cast<float>(t_max) : std::numeric_limits<float>::infinity();
  rh.ray.mask = 0xFFFFFFFFu;
  rh.ray.flags = 0;
  rh.ray.time = 0.0f;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(impl_->scene, &context, &rh);
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return any;
  const Impl::MeshData& mesh = impl_->meshes[rh.hit.geomID];
  const Eigen::Vector3i& tri = mesh.triangles[rh.hit.primID];
  double t = rh.ray.tfar, b1 = rh.hit.u, b2 = rh.hit.v;
  RefineTriangle(origin,
                 direction,
                 mesh.vertices[tri[0]],
                 mesh.vertices[tri[1]],
                 mesh.vertices[tri[2]],
                 &t,
                 &b1,
                 &b2);
  if (!(t > t_min && t < t_max)) {
    // Float and double disagree about the range only within rounding: keep Embree's t.
    t = rh.ray.tfar;
    if (!(t > t_min && t < t_max)) return any;
  }
  const double b0 = 1.0 - b1 - b2;
  hit->t = t;
  hit->point = origin + t * direction;
  const Eigen::Vector3d& a = mesh.vertices[tri[0]];
  const Eigen::Vector3d geometric =
      (mesh.vertices[tri[1]] - a).cross(mesh.vertices[tri[2]] - a).normalized();
  if (!mesh.normals.empty()) {
    Eigen::Vector3d n =
        b0 * mesh.normals[tri[0]] + b1 * mesh.normals[tri[1]] + b2 * mesh.normals[tri[2]];
    hit->normal = n.norm() > 0.0 ? Eigen::Vector3d(n.normalized()) : geometric;
  } else {
    hit->normal = geometric;
  }
  hit->object = mesh.object;
  hit->triangle = static_cast<int>(rh.hit.primID);
  if (!mesh.uvs.empty()) {
    const Eigen::Vector2d uv = b0 * mesh.uvs[tri[0]].cast<double>() +
                               b1 * mesh.uvs[tri[1]].cast<double>() +
                               b2 * mesh.uvs[tri[2]].cast<double>();
    hit->texcoord = uv;
  } else {
    hit->texcoord = Eigen::Vector2d::Constant(std::numeric_limits<double>::quiet_NaN());
  }
  return true;
}

bool SceneTracer::Occluded(const Eigen::Vector3d& origin,
                           const Eigen::Vector3d& direction,
                           double t_min,
                           double t_max) const {
  if (AnyIntersection(impl_->primitives, origin, direction, t_min, t_max)) return true;
  if (impl_->scene == nullptr) return false;
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRay ray;
  ray.org_x = static_cast<float>(origin.x());
  ray.org_y = static_cast<float>(origin.y());
  ray.org_z = static_cast<float>(origin.z());
  ray.dir_x = static_cast<float>(direction.x());
  ray.dir_y = static_cast<float>(direction.y());
  ray.dir_z = static_cast<float>(direction.z());
  ray.tnear = static_cast<float>(t_min);
  ray.tfar =
      std::isfinite(t_max) ? static_cast<float>(t_max) : std::numeric_limits<float>::infinity();
  ray.mask = 0xFFFFFFFFu;
  ray.flags = 0;
  ray.time = 0.0f;
  rtcOccluded1(impl_->scene, &context, &ray);
  return ray.tfar < 0.0f;  // Embree sets tfar = -inf on a hit
}

Eigen::Vector2d PlanarTexcoord(const Primitive& p, const Eigen::Vector3d& point) {
  const Eigen::Vector3d r = point - p.center;
  double x = 0.0, y = 0.0;
  if (p.kind == PrimitiveKind::kPlane) {
    Eigen::Vector3d e1, e2;
    p.PlaneAxes(&e1, &e2);
    x = r.dot(e1);
    y = r.dot(e2);
  } else {
    const Eigen::Vector3d local = p.rotation.transpose() * r;
    x = local.x();
    y = local.y();
  }
  return Eigen::Vector2d(x / p.texture_size_mm + 0.5, y / p.texture_size_mm + 0.5);
}

double AlbedoAt(const Primitive& p, const RayHit& hit) {
  if (!p.texture || p.texture->empty()) return p.albedo;
  const cv::Mat& tex = *p.texture;
  if (!hit.texcoord.allFinite()) return p.albedo;
  // Bilinear, repeated: texel centres at (i + 0.5)/width.
  const double fx = hit.texcoord.x() * tex.cols - 0.5, fy = hit.texcoord.y() * tex.rows - 0.5;
  const double x0 = std::floor(fx), y0 = std::floor(fy);
  const double ax = fx - x0, ay = fy - y0;
  auto wrap = [](long i, int n) { return static_cast<int>(((i % n) + n) % n); };
  const int xa = wrap(static_cast<long>(x0), tex.cols),
            xb = wrap(static_cast<long>(x0) + 1, tex.cols);
  const int ya = wrap(static_cast<long>(y0), tex.rows),
            yb = wrap(static_cast<long>(y0) + 1, tex.rows);
  const double t = (1 - ax) * (1 - ay) * tex.at<float>(ya, xa) +
                   ax * (1 - ay) * tex.at<float>(ya, xb) + (1 - ax) * ay * tex.at<float>(yb, xa) +
                   ax * ay * tex.at<float>(yb, xb);
  return p.albedo * t;
}

}  // namespace fringe
