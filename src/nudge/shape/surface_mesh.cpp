// Surface meshes of completed objects (thesis §4.3) on PCL 1.13's greedy projection triangulation
// and Poisson reconstruction. Besides lccp_baseline.cpp the only translation unit of nudge that
// includes PCL: both classes are used with pcl::PointNormal, for which libpcl_surface holds the
// explicit instantiations, so no PCL template implementation (impl/*.hpp) is compiled here.

#include "nudge/shape/surface_mesh.hpp"

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/surface/gp3.h>
#include <pcl/surface/poisson.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <map>
#include <mutex>
#include <numeric>
#include <queue>
#include <set>
#include <sstream>
#include <tuple>

#include "nudge/core/check.hpp"
#include "nudge/geometry/kdtree.hpp"
#include "nudge/geometry/normals.hpp"

namespace nudge::shape {

namespace {

constexpr double kDegToRad = M_PI / 180.0;

/// "MeshConfig.field = value: constraint" for validate().
template <typename T>
std::string bad(const char* field, const T& value, const char* constraint) {
  std::ostringstream os;
  os << "MeshConfig." << field << " = " << value << ": " << constraint;
  return os.str();
}

bool positiveFinite(double v) { return std::isfinite(v) && v > 0.0; }

/// PCL's Poisson keeps process-global state (TreeNodeData::UseIndex, the octree node allocator
/// set by TreeOctNode::SetAllocator), so concurrent reconstructions would corrupt each other.
std::mutex& poissonMutex() {
  static std::mutex m;
  return m;
}

/// Removes the vertices no face uses, renumbering the faces; keeps normals in step.
void compactVertices(TriangleMesh& mesh) {
  std::vector<int> new_index(mesh.vertices.size(), -1);
  int next = 0;
  for (auto& f : mesh.faces) {
    for (int k = 0; k < 3; ++k) {
      int& slot = new_index[static_cast<std::size_t>(f[k])];
      if (slot < 0) slot = next++;
      f[k] = slot;
    }
  }
  std::vector<Eigen::Vector3d> vertices(static_cast<std::size_t>(next));
  std::vector<Eigen::Vector3d> normals(mesh.normals.empty() ? 0 : static_cast<std::size_t>(next));
  for (std::size_t i = 0; i < new_index.size(); ++i) {
    if (new_index[i] < 0) continue;
    vertices[static_cast<std::size_t>(new_index[i])] = mesh.vertices[i];
    if (!normals.empty()) normals[static_cast<std::size_t>(new_index[i])] = mesh.normals[i];
  }
  mesh.vertices = std::move(vertices);
  mesh.normals = std::move(normals);
}

/// Closes the holes of at most `max_edges` boundary edges by a fan of triangles wound like their
/// neighbours; returns how many. Boundary half-edges (a -> b of a face with no face holding
/// b -> a) are chained into loops v0 -> v1 -> ... -> v0; the fan (v0, v[i+1], v[i]) holds the
/// reverse of each. Loops through a vertex with two outgoing boundary half-edges (a non-manifold
/// vertex) are left alone.
int fillSmallHoles(TriangleMesh& mesh, int max_edges) {
  std::set<std::pair<int, int>> half_edges;
  for (const auto& f : mesh.faces)
    for (int k = 0; k < 3; ++k) half_edges.emplace(f[k], f[(k + 1) % 3]);
  std::map<int, int> next;  // boundary half-edge start -> end
  std::set<int> ambiguous;
  for (const auto& [a, b] : half_edges) {
    if (half_edges.count({b, a})) continue;
    if (!next.emplace(a, b).second) ambiguous.insert(a);
  }
  int filled = 0;
  std::set<int> used;
  for (const auto& [start, unused] : next) {
    if (used.count(start) || ambiguous.count(start)) continue;
    std::vector<int> loop = {start};
    int v = next.at(start);
    bool ok = true;
    while (v != start) {
      const auto it = next.find(v);
      if (it == next.end() || ambiguous.count(v) || used.count(v) ||
          static_cast<int>(loop.size()) >= max_edges) {
        ok = false;
        break;
      }
      loop.push_back(v);
      v = it->second;
    }
    for (const int u : loop) used.insert(u);
    if (!ok || loop.size() < 3) continue;
    for (std::size_t i = 1; i + 1 < loop.size(); ++i)
      mesh.faces.emplace_back(loop[0], loop[i + 1], loop[i]);
    ++filled;
  }
  return filled;
}

/// Area-weighted vertex normals from the faces (unit; zero where all adjacent faces are
/// degenerate).
std::vector<Eigen::Vector3d> faceWeightedNormals(const TriangleMesh& mesh) {
  std::vector<Eigen::Vector3d> n(mesh.vertices.size(), Eigen::Vector3d::Zero());
  for (const auto& f : mesh.faces) {
    const Eigen::Vector3d& a = mesh.vertices[static_cast<std::size_t>(f[0])];
    const Eigen::Vector3d c = (mesh.vertices[static_cast<std::size_t>(f[1])] - a)
                                  .cross(mesh.vertices[static_cast<std::size_t>(f[2])] - a);
    for (int k = 0; k < 3; ++k) n[static_cast<std::size_t>(f[k])] += c;  // |c| = 2 area
  }
  for (auto& v : n) {
    const double len = v.norm();
    if (len > 0.0) v /= len;
  }
  return n;
}

/// NormalOrientation::kPropagated (Hoppe et al. 1992, §3.3): Prim's minimum spanning tree over
/// the tangent-plane-restricted k-NN graph with weights 1 - |n_i . n_j|; each normal reached is
/// flipped to agree with its parent. Normals with oriented[i] = 1 (given by the caller) are kept
/// and passed on as they are. Zero normals are skipped.
void propagateOrientation(const std::vector<Eigen::Vector3f>& points,
                          std::vector<Eigen::Vector3f>& normals, const std::vector<char>& oriented,
                          const KdTree3f& tree, const Eigen::Vector3f& interior,
                          const MeshConfig& config) {
  const std::size_t n = points.size();
  const float max_sin = static_cast<float>(std::sin(config.orientation_max_tilt_deg * kDegToRad));
  // Symmetric graph: j is a neighbour of i if each lies near the other's tangent plane.
  std::vector<std::vector<int>> adjacency(n);
  std::vector<KdNeighbor> found;
  for (std::size_t i = 0; i < n; ++i) {
    if (normals[i].squaredNorm() == 0.0f) continue;
    tree.knn(points[i], config.orientation_k, found);
    for (const KdNeighbor& nb : found) {
      const auto j = static_cast<std::size_t>(nb.index);
      if (j == i || normals[j].squaredNorm() == 0.0f) continue;
      const Eigen::Vector3f d = points[j] - points[i];
      const float len = d.norm();
      if (std::abs(normals[i].dot(d)) > max_sin * len ||
          std::abs(normals[j].dot(d)) > max_sin * len)
        continue;
      adjacency[i].push_back(static_cast<int>(j));
      adjacency[j].push_back(static_cast<int>(i));
    }
  }
  // Parts one after the other, each started at its unvisited point farthest from the interior
  // point and afterwards turned as a whole to point away from the interior point on balance (the
  // sum of n . (p - c) / |p - c| over the part): a vote of all its points rather than the word of
  // one, whose PCA normal may be arbitrary (at a box's corner, say).
  std::vector<std::size_t> seeds(n);
  std::iota(seeds.begin(), seeds.end(), std::size_t{0});
  std::vector<float> dist(n);
  for (std::size_t i = 0; i < n; ++i) dist[i] = (points[i] - interior).norm();
  std::stable_sort(seeds.begin(), seeds.end(),
                   [&](std::size_t a, std::size_t b) { return dist[a] > dist[b]; });
  std::vector<char> visited(n, 0);
  std::vector<std::size_t> part;
  using Item = std::tuple<float, int, int>;  // weight, point, parent
  std::priority_queue<Item, std::vector<Item>, std::greater<>> queue;
  for (const std::size_t seed : seeds) {
    if (visited[seed] || normals[seed].squaredNorm() == 0.0f) continue;
    part.clear();
    bool has_given = false;
    queue.emplace(0.0f, static_cast<int>(seed), -1);
    while (!queue.empty()) {
      const auto [w, i, parent] = queue.top();
      queue.pop();
      const auto ui = static_cast<std::size_t>(i);
      if (visited[ui]) continue;
      visited[ui] = 1;
      part.push_back(ui);
      if (oriented[ui]) {
        has_given = true;
      } else if (parent >= 0 && normals[ui].dot(normals[static_cast<std::size_t>(parent)]) < 0.0f) {
        normals[ui] = -normals[ui];
      }
      for (const int j : adjacency[ui]) {
        if (visited[static_cast<std::size_t>(j)]) continue;
        queue.emplace(1.0f - std::abs(normals[ui].dot(normals[static_cast<std::size_t>(j)])), j, i);
      }
    }
    // A part that holds given normals has taken its orientation from them.
    if (has_given) continue;
    double vote = 0.0;
    for (const std::size_t i : part)
      if (dist[i] > 0.0f) vote += normals[i].dot(points[i] - interior) / dist[i];
    if (vote < 0.0)
      for (const std::size_t i : part) normals[i] = -normals[i];
  }
}

/// The input prepared for PCL: distinct finite points with oriented unit normals.
struct Prepared {
  std::vector<Eigen::Vector3f> points;
  std::vector<Eigen::Vector3f> normals;
  double spacing_m = 0.0;
  int duplicates = 0;
  int estimated = 0;
};

Prepared prepare(std::span<const Eigen::Vector3f> points_W,
                 std::span<const Eigen::Vector3f> normals_W, const MeshConfig& config) {
  const std::size_t n = points_W.size();
  NUDGE_CHECK(normals_W.empty() || normals_W.size() == n, "meshFromPoints: ", normals_W.size(),
              " normals for ", n, " points (give none or one per point)");
  for (std::size_t i = 0; i < n; ++i)
    NUDGE_CHECK(points_W[i].allFinite(), "meshFromPoints: point ", i, " is not finite");

  // Repeats out: greedy projection's neighbourhood radius is mu times the distance
  // to the nearest other point, 0 for a repeat, which then connects to nothing.
  std::vector<std::size_t> order(n);
  std::iota(order.begin(), order.end(), std::size_t{0});
  auto key = [&](std::size_t i) {
    return std::make_tuple(points_W[i].x(), points_W[i].y(), points_W[i].z());
  };
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return key(a) < key(b); });
  std::vector<char> keep(n, 1);
  for (std::size_t k = 1; k < n; ++k)
    if (key(order[k]) == key(order[k - 1])) keep[order[k]] = 0;
  Prepared p;
  std::vector<Eigen::Vector3f> given;
  for (std::size_t i = 0; i < n; ++i) {
    if (!keep[i]) {
      ++p.duplicates;
      continue;
    }
    p.points.push_back(points_W[i]);
    if (!normals_W.empty()) given.push_back(normals_W[i]);
  }
  NUDGE_CHECK(p.points.size() >= 3, "meshFromPoints: ", p.points.size(),
              " distinct points (at least 3 needed)");

  // Collinear or coincident points span no surface: the second principal extent must not vanish
  // against the first (1e-6: a 1 um wide band along a 1 m line, far below any sensor).
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& q : p.points) mean += q.cast<double>();
  mean /= static_cast<double>(p.points.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& q : p.points) {
    const Eigen::Vector3d d = q.cast<double>() - mean;
    cov += d * d.transpose();
  }
  const Eigen::Vector3d ev = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(cov).eigenvalues();
  NUDGE_CHECK(ev[1] > 1e-12 * ev[2], "meshFromPoints: the ", p.points.size(),
              " points are collinear (no surface to mesh)");

  // Spacing: median distance to the nearest other point.
  const KdTree3f tree(p.points);
  std::vector<double> nn(p.points.size());
  std::vector<KdNeighbor> found;
  for (std::size_t i = 0; i < p.points.size(); ++i) {
    tree.knn(p.points[i], 2, found);
    nn[i] = std::sqrt(static_cast<double>(found.back().sq_dist));
  }
  auto mid = nn.begin() + static_cast<std::ptrdiff_t>(nn.size() / 2);
  std::nth_element(nn.begin(), mid, nn.end());
  p.spacing_m = *mid;

  // Normals: the given ones where valid, PCA ones oriented by the config elsewhere.
  p.normals.assign(p.points.size(), Eigen::Vector3f::Zero());
  std::vector<std::size_t> missing;
  for (std::size_t i = 0; i < p.points.size(); ++i) {
    const bool have = !given.empty() && given[i].allFinite() && given[i].squaredNorm() > 0.0f;
    if (have)
      p.normals[i] = given[i].normalized();
    else
      missing.push_back(i);
  }
  if (!missing.empty()) {
    KnnNormalConfig nc;
    nc.k = config.normal_k;
    nc.num_threads = config.num_threads;
    const NormalResult est = estimateKnnNormals(PointCloud::fromPoints(p.points), nc);
    std::vector<char> oriented(p.points.size(), 1);
    for (const std::size_t i : missing) {
      p.normals[i] = est.normals_W[i];
      oriented[i] = 0;
      ++p.estimated;
    }
    const Eigen::Vector3f interior =
        config.interior_W ? config.interior_W->cast<float>() : mean.cast<float>();
    if (config.orientation == NormalOrientation::kTowardsViewpoint) {
      const Eigen::Vector3f eye = config.viewpoint_W->cast<float>();
      for (const std::size_t i : missing)
        if (p.normals[i].dot(eye - p.points[i]) < 0.0f) p.normals[i] = -p.normals[i];
    } else if (config.orientation == NormalOrientation::kAwayFromInterior) {
      for (const std::size_t i : missing)
        if (p.normals[i].dot(p.points[i] - interior) < 0.0f) p.normals[i] = -p.normals[i];
    } else {
      propagateOrientation(p.points, p.normals, oriented, tree, interior, config);
    }
  }
  // Points whose normal could not be estimated (collinear neighbourhoods) are left out.
  std::size_t w = 0;
  for (std::size_t i = 0; i < p.points.size(); ++i) {
    if (p.normals[i].squaredNorm() == 0.0f) continue;
    p.points[w] = p.points[i];
    p.normals[w] = p.normals[i];
    ++w;
  }
  NUDGE_CHECK(w >= 3, "meshFromPoints: normals could be estimated for only ", w, " of ",
              p.points.size(), " points (are they nearly collinear?)");
  p.points.resize(w);
  p.normals.resize(w);
  return p;
}

pcl::PointCloud<pcl::PointNormal>::Ptr toPcl(const Prepared& p) {
  auto cloud = std::make_shared<pcl::PointCloud<pcl::PointNormal>>();
  cloud->resize(p.points.size());
  cloud->width = static_cast<std::uint32_t>(p.points.size());
  cloud->height = 1;
  cloud->is_dense = true;
  for (std::size_t i = 0; i < p.points.size(); ++i) {
    pcl::PointNormal& q = (*cloud)[i];
    q.getVector3fMap() = p.points[i];
    q.getNormalVector3fMap() = p.normals[i];
    q.curvature = 0.0f;
  }
  return cloud;
}

/// Triangles of PCL polygons (fans for any polygon of more than 3 corners).
std::vector<Eigen::Vector3i> toFaces(const std::vector<pcl::Vertices>& polygons) {
  std::vector<Eigen::Vector3i> faces;
  faces.reserve(polygons.size());
  for (const auto& poly : polygons) {
    const auto& v = poly.vertices;
    for (std::size_t k = 2; k < v.size(); ++k)
      faces.emplace_back(static_cast<int>(v[0]), static_cast<int>(v[k - 1]),
                         static_cast<int>(v[k]));
  }
  return faces;
}

/// Greedy projection triangulation of the prepared points; vertices are the input points.
TriangleMesh greedyProjection(const Prepared& p, const MeshConfig& config, double radius_m) {
  const auto cloud = toPcl(p);
  pcl::GreedyProjectionTriangulation<pcl::PointNormal> gp3;
  gp3.setInputCloud(cloud);
  gp3.setSearchRadius(radius_m);
  gp3.setMu(config.gp3_mu);
  gp3.setMaximumNearestNeighbors(config.gp3_max_nearest_neighbors);
  gp3.setMaximumSurfaceAngle(config.gp3_max_surface_angle_deg * kDegToRad);
  gp3.setMinimumAngle(config.gp3_min_angle_deg * kDegToRad);
  gp3.setMaximumAngle(config.gp3_max_angle_deg * kDegToRad);
  // The normals are oriented (prepare()), which lets GP3 wind its triangles consistently.
  gp3.setNormalConsistency(true);
  gp3.setConsistentVertexOrdering(true);
  std::vector<pcl::Vertices> polygons;
  gp3.reconstruct(polygons);

  TriangleMesh mesh;
  mesh.vertices.reserve(p.points.size());
  mesh.normals.reserve(p.points.size());
  for (std::size_t i = 0; i < p.points.size(); ++i) {
    mesh.vertices.push_back(p.points[i].cast<double>());
    mesh.normals.push_back(p.normals[i].cast<double>());
  }
  mesh.faces = toFaces(polygons);
  // Wind each triangle counter-clockwise about its corners' mean normal (GP3's ordering follows
  // the normals too; this makes it hold for every triangle).
  for (auto& f : mesh.faces) {
    const Eigen::Vector3d& a = mesh.vertices[static_cast<std::size_t>(f[0])];
    const Eigen::Vector3d& b = mesh.vertices[static_cast<std::size_t>(f[1])];
    const Eigen::Vector3d& c = mesh.vertices[static_cast<std::size_t>(f[2])];
    const Eigen::Vector3d n = mesh.normals[static_cast<std::size_t>(f[0])] +
                              mesh.normals[static_cast<std::size_t>(f[1])] +
                              mesh.normals[static_cast<std::size_t>(f[2])];
    if ((b - a).cross(c - a).dot(n) < 0.0) std::swap(f[1], f[2]);
  }
  return mesh;
}

/// Poisson reconstruction of the prepared points at octree `depth`; `filled_holes` counts the
/// holes left by PCL that were closed.
TriangleMesh poisson(const Prepared& p, const MeshConfig& config, int depth, int& filled_holes) {
  const auto cloud = toPcl(p);
  pcl::Poisson<pcl::PointNormal> poisson;
  poisson.setInputCloud(cloud);
  poisson.setDepth(depth);
  poisson.setSamplesPerNode(static_cast<float>(config.poisson_samples_per_node));
  poisson.setScale(static_cast<float>(config.poisson_scale));
  poisson.setThreads(1);
  pcl::PointCloud<pcl::PointNormal> vertices;
  std::vector<pcl::Vertices> polygons;
  {
    const std::lock_guard<std::mutex> lock(poissonMutex());
    poisson.reconstruct(vertices, polygons);
  }
  TriangleMesh mesh;
  mesh.vertices.reserve(vertices.size());
  for (const auto& v : vertices) mesh.vertices.push_back(v.getVector3fMap().cast<double>());
  mesh.faces = toFaces(polygons);
  const int nv = static_cast<int>(mesh.vertices.size());
  for (const auto& f : mesh.faces)
    NUDGE_CHECK(f.minCoeff() >= 0 && f.maxCoeff() < nv,
                "meshFromPoints: PCL's Poisson returned a face outside its ", nv, " vertices");
  if (mesh.faces.empty()) return mesh;

  // Orientation: the iso-surface's winding depends on the sign convention of the indicator, so
  // compare it with the input normals at the nearest input points and flip all faces if most
  // disagree (area-weighted vote).
  const KdTree3f tree(p.points);
  double agree = 0.0;
  for (const auto& f : mesh.faces) {
    const Eigen::Vector3d& a = mesh.vertices[static_cast<std::size_t>(f[0])];
    const Eigen::Vector3d& b = mesh.vertices[static_cast<std::size_t>(f[1])];
    const Eigen::Vector3d& c = mesh.vertices[static_cast<std::size_t>(f[2])];
    const Eigen::Vector3d area_normal = (b - a).cross(c - a);
    const KdNeighbor nn = tree.nearest(((a + b + c) / 3.0).cast<float>());
    agree += area_normal.dot(p.normals[static_cast<std::size_t>(nn.index)].cast<double>());
  }
  if (agree < 0.0)
    for (auto& f : mesh.faces) std::swap(f[1], f[2]);
  // PCL 1.13's bundled PoissonRecon (3rdparty/poisson4, multi_grid_octree_data.hpp) now and then
  // fails to pair two iso-edge roots where octree cells of different depths meet (it prints
  // "Vertex pair not in list") and drops the triangle there: a hole of 3-6 edges in an
  // otherwise closed surface. Such holes are closed; 8 edges covers them, while a real opening
  // (a thin wall the octree could not resolve) is far longer and stays open.
  filled_holes = fillSmallHoles(mesh, 8);
  mesh.normals = faceWeightedNormals(mesh);
  return mesh;
}

}  // namespace

std::string MeshConfig::validate() const {
  if (method != MeshMethod::kGreedyProjection && method != MeshMethod::kPoisson)
    return bad("method", static_cast<int>(method), "must be a value of MeshMethod");
  if (normal_k < 3) return bad("normal_k", normal_k, "must be >= 3 (a plane needs 3 points)");
  if (orientation != NormalOrientation::kAwayFromInterior &&
      orientation != NormalOrientation::kPropagated &&
      orientation != NormalOrientation::kTowardsViewpoint)
    return bad("orientation", static_cast<int>(orientation),
               "must be a value of NormalOrientation");
  const bool towards = orientation == NormalOrientation::kTowardsViewpoint;
  if (towards && !viewpoint_W)
    return bad("viewpoint_W", "unset", "orientation kTowardsViewpoint needs a viewpoint");
  if (!towards && viewpoint_W)
    return bad("viewpoint_W", viewpoint_W->transpose(),
               "is used only by orientation kTowardsViewpoint");
  if (towards && interior_W)
    return bad("interior_W", interior_W->transpose(),
               "is not used by orientation kTowardsViewpoint");
  if (viewpoint_W && !viewpoint_W->allFinite())
    return bad("viewpoint_W", viewpoint_W->transpose(), "must be finite");
  if (interior_W && !interior_W->allFinite())
    return bad("interior_W", interior_W->transpose(), "must be finite");
  if (orientation_k < 2) return bad("orientation_k", orientation_k, "must be >= 2");
  if (!(orientation_max_tilt_deg > 0.0 && orientation_max_tilt_deg <= 90.0))
    return bad("orientation_max_tilt_deg", orientation_max_tilt_deg, "must be in (0, 90]");
  if (num_threads < 0) return bad("num_threads", num_threads, "must be >= 0 (0 = all)");
  if (!(gp3_search_radius_m >= 0.0) || !std::isfinite(gp3_search_radius_m))
    return bad("gp3_search_radius_m", gp3_search_radius_m, "must be finite and >= 0 (0 = auto)");
  if (!positiveFinite(gp3_radius_factor))
    return bad("gp3_radius_factor", gp3_radius_factor, "must be finite and > 0");
  if (!positiveFinite(gp3_mu)) return bad("gp3_mu", gp3_mu, "must be finite and > 0");
  if (gp3_max_nearest_neighbors < 3)
    return bad("gp3_max_nearest_neighbors", gp3_max_nearest_neighbors, "must be >= 3");
  if (!(gp3_max_surface_angle_deg > 0.0 && gp3_max_surface_angle_deg <= 180.0))
    return bad("gp3_max_surface_angle_deg", gp3_max_surface_angle_deg, "must be in (0, 180]");
  if (!(gp3_min_angle_deg >= 0.0 && gp3_min_angle_deg < 60.0))
    return bad("gp3_min_angle_deg", gp3_min_angle_deg,
               "must be in [0, 60) (a triangle's smallest angle is at most 60)");
  if (!(gp3_max_angle_deg >= 60.0 && gp3_max_angle_deg < 180.0))
    return bad("gp3_max_angle_deg", gp3_max_angle_deg,
               "must be in [60, 180) (a triangle's largest angle is at least 60)");
  if (poisson_depth != 0 && (poisson_depth < 5 || poisson_depth > 12))
    return bad("poisson_depth", poisson_depth,
               "must be 0 (auto) or in [5, 12] (PCL's minimum depth is 5; 12 is 4096^3 cells)");
  if (!positiveFinite(poisson_cell_factor))
    return bad("poisson_cell_factor", poisson_cell_factor, "must be finite and > 0");
  if (!(poisson_samples_per_node >= 1.0) || !std::isfinite(poisson_samples_per_node))
    return bad("poisson_samples_per_node", poisson_samples_per_node, "must be finite and >= 1");
  if (!(poisson_scale >= 1.0) || !std::isfinite(poisson_scale))
    return bad("poisson_scale", poisson_scale,
               "must be finite and >= 1 (the cube must contain the points)");
  return {};
}

MeshResult meshFromPoints(std::span<const Eigen::Vector3f> points_W,
                          std::span<const Eigen::Vector3f> normals_W, const MeshConfig& config) {
  const auto t0 = std::chrono::steady_clock::now();
  const std::string error = config.validate();
  NUDGE_CHECK(error.empty(), "meshFromPoints: ", error);
  const Prepared p = prepare(points_W, normals_W, config);

  MeshResult r;
  r.input_points = static_cast<int>(points_W.size());
  r.duplicate_points = p.duplicates;
  r.estimated_normals = p.estimated;
  r.spacing_m = p.spacing_m;
  const char* method = "";
  if (config.method == MeshMethod::kGreedyProjection) {
    method = "greedy projection";
    const double radius = config.gp3_search_radius_m > 0.0 ? config.gp3_search_radius_m
                                                           : config.gp3_radius_factor * p.spacing_m;
    r.mesh = greedyProjection(p, config, radius);
  } else {
    method = "Poisson";
    int depth = config.poisson_depth;
    if (depth == 0) {
      // The smallest depth whose finest cell is at most poisson_cell_factor spacings.
      Eigen::Vector3f lo = p.points[0], hi = p.points[0];
      for (const auto& q : p.points) {
        lo = lo.cwiseMin(q);
        hi = hi.cwiseMax(q);
      }
      const double extent = config.poisson_scale * static_cast<double>((hi - lo).maxCoeff());
      const double cell = config.poisson_cell_factor * p.spacing_m;
      depth = cell > 0.0 ? static_cast<int>(std::ceil(std::log2(extent / cell))) : 10;
      depth = std::clamp(depth, 5, 10);
    }
    r.poisson_depth = depth;
    r.mesh = poisson(p, config, depth, r.filled_holes);
  }
  NUDGE_CHECK(!r.mesh.faces.empty(), "meshFromPoints: ", method, " produced no triangle from ",
              p.points.size(), " points (spacing ", 1000.0 * p.spacing_m, " mm)");
  const std::size_t vertices_before = r.mesh.vertices.size();
  compactVertices(r.mesh);
  if (config.method == MeshMethod::kGreedyProjection)
    r.unused_points = static_cast<int>(vertices_before - r.mesh.vertices.size());
  r.closed = isClosed(r.mesh);
  // Vertices far from the data: more than 4 spacings (the Poisson surface sits within about one
  // spacing of the points it fits, and greedy projection's vertices are points).
  {
    const KdTree3f tree(p.points);
    const auto far_sq = static_cast<float>(16.0 * p.spacing_m * p.spacing_m);
    int far = 0;
    for (const auto& v : r.mesh.vertices)
      if (tree.nearest(v.cast<float>()).sq_dist > far_sq) ++far;
    r.far_vertex_fraction = static_cast<double>(far) / static_cast<double>(r.mesh.vertices.size());
  }
  r.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  std::ostringstream msg;
  msg << method << ": " << r.mesh.vertices.size() << " vertices, " << r.mesh.faces.size()
      << " triangles from " << p.points.size() << " points, " << (r.closed ? "closed" : "open");
  if (r.poisson_depth > 0) msg << ", depth " << r.poisson_depth;
  if (r.filled_holes > 0) msg << ", " << r.filled_holes << " small holes closed";
  if (r.unused_points > 0) msg << ", " << r.unused_points << " points unused";
  if (r.far_vertex_fraction > 0.0)
    msg << ", " << 100.0 * r.far_vertex_fraction << " % of the vertices far from the points";
  r.message = msg.str();
  return r;
}

MeshResult meshFromPoints(const PointCloud& cloud, const MeshConfig& config) {
  const std::string error = cloud.validate();
  NUDGE_CHECK(error.empty(), "meshFromPoints: invalid cloud: ", error);
  return meshFromPoints(std::span<const Eigen::Vector3f>(cloud.points_W),
                        std::span<const Eigen::Vector3f>(cloud.normals_W), config);
}

}  // namespace nudge::shape
