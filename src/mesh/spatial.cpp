// The only translation unit that includes Embree.
#include <embree3/rtcore.h>
#include <sd/core/error.h>
#include <sd/core/mesh/geometry.h>
#include <sd/core/mesh/spatial.h>

#include <cmath>
#include <limits>
#include <vector>

namespace sd {

struct MeshIndex::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  ~Impl() {
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
  }
};

namespace {
// One Embree device for the process (creating one costs about a millisecond; devices are
// thread-safe). Each index holds a reference.
RTCDevice shared_device() {
  static RTCDevice device = rtcNewDevice(nullptr);
  if (device) rtcRetainDevice(device);
  return device;
}
}  // namespace

namespace {
struct ClosestQuery {
  const Mesh* mesh;
  Eigen::Vector3d p;
  MeshIndex::Closest best;
};

bool closest_callback(RTCPointQueryFunctionArguments* args) {
  auto* q = static_cast<ClosestQuery*>(args->userPtr);
  const Mesh& m = *q->mesh;
  const int f = static_cast<int>(args->primID);
  const Eigen::Vector3d c = closest_point_on_triangle(q->p, m.V.row(m.F(f, 0)), m.V.row(m.F(f, 1)), m.V.row(m.F(f, 2)));
  const double d = (c - q->p).norm();
  if (d < q->best.distance) {
    q->best = {c, f, d};
    // Shrink the search radius (float, rounded up so the true closest is never culled).
    args->query->radius = std::nextafter(static_cast<float>(d), INFINITY);
    return true;
  }
  return false;
}
}  // namespace

MeshIndex::MeshIndex(const Mesh& mesh) : MeshIndex(mesh, false) {}

MeshIndex::MeshIndex(const Mesh& mesh, bool fast_build) : impl_(std::make_unique<Impl>()), mesh_(mesh) {
  if (mesh.F.rows() == 0) throw InvalidInput("MeshIndex: mesh has no faces");
  impl_->device = shared_device();
  if (!impl_->device) throw IoError("MeshIndex: Embree device could not be created");
  impl_->scene = rtcNewScene(impl_->device);
  rtcSetSceneFlags(impl_->scene, RTC_SCENE_FLAG_ROBUST);
  RTCGeometry geom = rtcNewGeometry(impl_->device, RTC_GEOMETRY_TYPE_TRIANGLE);
  if (fast_build) {
    // Embree's Morton builder: several times faster to build, a little slower to traverse.
    rtcSetSceneBuildQuality(impl_->scene, RTC_BUILD_QUALITY_LOW);
    rtcSetGeometryBuildQuality(geom, RTC_BUILD_QUALITY_LOW);
  }
  auto* vb = static_cast<float*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                         3 * sizeof(float), static_cast<std::size_t>(mesh.V.rows())));
  auto* ib = static_cast<unsigned*>(rtcSetNewGeometryBuffer(
      geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), static_cast<std::size_t>(mesh.F.rows())));
  if (!vb || !ib) throw IoError("MeshIndex: Embree could not allocate buffers");
  for (Eigen::Index i = 0; i < mesh.V.rows(); ++i)
    for (int c = 0; c < 3; ++c) vb[3 * i + c] = static_cast<float>(mesh.V(i, c));
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f)
    for (int c = 0; c < 3; ++c) {
      if (mesh.F(f, c) < 0 || mesh.F(f, c) >= mesh.V.rows())
        throw InvalidInput("MeshIndex: face " + std::to_string(f) + " references a missing vertex");
      ib[3 * f + c] = static_cast<unsigned>(mesh.F(f, c));
    }
  rtcCommitGeometry(geom);
  rtcAttachGeometry(impl_->scene, geom);
  rtcReleaseGeometry(geom);
  rtcCommitScene(impl_->scene);
}

MeshIndex::~MeshIndex() = default;

MeshIndex::Closest MeshIndex::closest_point(const Eigen::Vector3d& p) const { return closest_point(p, -1); }

MeshIndex::Closest MeshIndex::closest_point(const Eigen::Vector3d& p, int hint_face) const {
  ClosestQuery q{&mesh_, p, {}};
  RTCPointQuery query;
  query.x = static_cast<float>(p.x());
  query.y = static_cast<float>(p.y());
  query.z = static_cast<float>(p.z());
  query.radius = INFINITY;
  if (hint_face >= 0 && hint_face < mesh_.F.rows()) {
    // The hint face's distance bounds the answer: start the search there (rounded up in float,
    // so faces at that distance are still visited).
    const Eigen::Vector3d c = closest_point_on_triangle(
        p, mesh_.V.row(mesh_.F(hint_face, 0)), mesh_.V.row(mesh_.F(hint_face, 1)), mesh_.V.row(mesh_.F(hint_face, 2)));
    q.best = {c, hint_face, (c - p).norm()};
    query.radius =
        static_cast<float>(q.best.distance * (1 + 1e-6)) +
        4 * std::numeric_limits<float>::epsilon() * static_cast<float>(p.cwiseAbs().maxCoeff() + q.best.distance);
  }
  query.time = 0.f;
  RTCPointQueryContext ctx;
  rtcInitPointQueryContext(&ctx);
  rtcPointQuery(impl_->scene, &query, &ctx, closest_callback, &q);
  return q.best;
}

namespace {
bool collect_callback(RTCPointQueryFunctionArguments* args) {
  static_cast<std::vector<int>*>(args->userPtr)->push_back(static_cast<int>(args->primID));
  return false;
}
}  // namespace

void MeshIndex::faces_near(const Eigen::Vector3d& center, double r, std::vector<int>& out) const {
  RTCPointQuery query;
  query.x = static_cast<float>(center.x());
  query.y = static_cast<float>(center.y());
  query.z = static_cast<float>(center.z());
  // Float rounding of the centre and bounds: widen a little so no face is missed.
  query.radius = static_cast<float>(r * (1 + 1e-5)) +
                 4 * std::numeric_limits<float>::epsilon() * static_cast<float>(center.cwiseAbs().maxCoeff() + r);
  query.time = 0.f;
  RTCPointQueryContext ctx;
  rtcInitPointQueryContext(&ctx);
  rtcPointQuery(impl_->scene, &query, &ctx, collect_callback, &out);
}

MeshIndex::Hit MeshIndex::ray(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double tmax) const {
  return ray(origin, dir, tmax, 0.0);
}

MeshIndex::Hit MeshIndex::ray(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double tmax,
                              double tmin) const {
  RTCRayHit rh;
  rh.ray.org_x = static_cast<float>(origin.x());
  rh.ray.org_y = static_cast<float>(origin.y());
  rh.ray.org_z = static_cast<float>(origin.z());
  rh.ray.dir_x = static_cast<float>(dir.x());
  rh.ray.dir_y = static_cast<float>(dir.y());
  rh.ray.dir_z = static_cast<float>(dir.z());
  rh.ray.tnear = static_cast<float>(tmin);
  rh.ray.tfar = std::isfinite(tmax) ? static_cast<float>(tmax) : INFINITY;
  rh.ray.mask = ~0u;
  rh.ray.flags = 0;
  rh.ray.time = 0.f;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  rtcIntersect1(impl_->scene, &ctx, &rh);
  Hit h;
  if (rh.hit.geomID != RTC_INVALID_GEOMETRY_ID) {
    h.hit = true;
    h.t = rh.ray.tfar;
    h.face = static_cast<int>(rh.hit.primID);
  }
  return h;
}

int MeshIndex::crossings(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir) const {
  // March from hit to hit, restarting just past each hit face.
  int count = 0;
  Eigen::Vector3d o = origin;
  const Eigen::Vector3d d = dir.normalized();
  Eigen::Vector3d lo = mesh_.V.colwise().minCoeff(), hi = mesh_.V.colwise().maxCoeff();
  const double eps = 1e-7 * (hi - lo).norm();
  for (int guard = 0; guard < 100000; ++guard) {
    const Hit h = ray(o, d);
    if (!h.hit) break;
    ++count;
    o = o + (h.t + eps) * d;
  }
  return count;
}

bool MeshIndex::inside(const Eigen::Vector3d& p) const {
  static const Eigen::Vector3d dirs[5] = {
      Eigen::Vector3d(0.5773, 0.5774, 0.5775), Eigen::Vector3d(-0.7071, 0.0012, 0.7070),
      Eigen::Vector3d(0.1230, -0.9923, 0.0101), Eigen::Vector3d(-0.3333, -0.3334, -0.8819),
      Eigen::Vector3d(0.8001, 0.4002, -0.4470)};
  int votes = 0;
  for (const auto& d : dirs) votes += crossings(p, d) % 2;
  return votes >= 3;
}

}  // namespace sd
