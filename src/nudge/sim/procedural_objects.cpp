#include "nudge/sim/procedural_objects.hpp"

#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <system_error>

#include "nudge/core/check.hpp"
#include "nudge/core/files.hpp"
#include "nudge/core/image_io.hpp"
#include "nudge/core/rng.hpp"
#include "nudge/core/triangle_mesh.hpp"
#include "nudge/sim/textures.hpp"

namespace nudge::sim {
namespace fs = std::filesystem;

namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;

constexpr int kTextureSizePx = 512;
/// The bottom 1/16 of the texture (32 rows) is plain base colour, for parts that should not show
/// the pattern (a mug's handle).
constexpr double kPlainStripV = 1.0 / 16.0;
/// Masses (density × visual volume) outside this range are clamped to it: a plausible range
/// for household objects a hand picks up, and within what the simulated gripper can lift.
constexpr double kMinMassKg = 0.05;
constexpr double kMaxMassKg = 0.8;
constexpr int kMaxCount = 1000;
constexpr int kMaxCollisionPieces = 64;  // two-digit file names; the bowl, the largest, uses 49

// =============================================================================================
// Convex hull (incremental quickhull with exact predicates) for the collision pieces.

/// Collision coordinates are snapped to multiples of 2^-24 m (60 nm). Every such value below
/// 0.5 m in magnitude is exactly a float, so the STL stores the hull's vertices without rounding,
/// and orientation tests on the integer coordinates are exact in 128-bit arithmetic: the hull is
/// convex to the last bit, whatever the coplanarity of the input (cylinder caps, wedge faces).
constexpr double kGridPerM = 16777216.0;    // 2^24
constexpr std::int64_t kMaxGrid = 8388608;  // 2^23: |x| < 0.5 m

__extension__ typedef __int128 Int128;  // GCC/Clang extension; exact 4×4 orientation tests
using GridPoint = std::array<std::int64_t, 3>;

/// Sign-exact orientation: > 0 when d lies on the side of plane (a, b, c) that its normal
/// (b - a) × (c - a) points to.
Int128 orient(const GridPoint& a, const GridPoint& b, const GridPoint& c, const GridPoint& d) {
  const std::int64_t ux = b[0] - a[0], uy = b[1] - a[1], uz = b[2] - a[2];
  const std::int64_t vx = c[0] - a[0], vy = c[1] - a[1], vz = c[2] - a[2];
  const std::int64_t wx = d[0] - a[0], wy = d[1] - a[1], wz = d[2] - a[2];
  // |u|, |v| < 2^24, so the cross product's terms are < 2^49: exact in int64.
  const std::int64_t nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
  return static_cast<Int128>(nx) * wx + static_cast<Int128>(ny) * wy + static_cast<Int128>(nz) * wz;
}

/// Convex hull of `input` (metres, |x| < 0.5 m) as a closed, outward-wound mesh of the hull's
/// vertices only, snapped to the 2^-24 m grid. Coplanar and collinear input is handled exactly.
/// Throws nudge::Error when the points span no volume or the result fails its own check.
TriangleMesh convexHull(const std::vector<Vector3d>& input) {
  std::vector<GridPoint> pts;
  for (const auto& p : input) {
    GridPoint g;
    for (int k = 0; k < 3; ++k) {
      NUDGE_CHECK(std::isfinite(p[k]) && std::abs(p[k]) * kGridPerM < kMaxGrid,
                  "convexHull: coordinate ", p[k], " m outside (-0.5, 0.5) m");
      g[k] = std::llround(p[k] * kGridPerM);
    }
    pts.push_back(g);
  }
  std::sort(pts.begin(), pts.end());
  pts.erase(std::unique(pts.begin(), pts.end()), pts.end());
  const int n = static_cast<int>(pts.size());
  NUDGE_CHECK(n >= 4, "convexHull: need at least 4 distinct points, got ", n);
  const auto toVec = [&](int i) {
    return Vector3d(pts[i][0] / kGridPerM, pts[i][1] / kGridPerM, pts[i][2] / kGridPerM);
  };

  struct Face {
    std::array<int, 3> v;
    Vector3d unit_normal;  // for choosing the farthest point only (not for decisions)
    bool alive;
    std::vector<int> outside;
  };
  std::vector<Face> faces;
  const auto above = [&](const Face& f, int i) {
    return orient(pts[f.v[0]], pts[f.v[1]], pts[f.v[2]], pts[i]) > 0;
  };
  const auto distance = [&](const Face& f, int i) {
    return f.unit_normal.dot(toVec(i) - toVec(f.v[0]));
  };
  const auto makeFace = [&](int a, int b, int c) {
    const Vector3d nrm = (toVec(b) - toVec(a)).cross(toVec(c) - toVec(a));
    return Face{{a, b, c}, nrm.normalized(), true, {}};
  };

  // Initial tetrahedron: four affinely independent points, found with exact tests.
  const int i0 = 0;  // the lexicographically smallest point
  int i1 = -1, i2 = -1, i3 = -1;
  for (int i = 1; i < n && i1 < 0; ++i) i1 = i;
  for (int i = 1; i < n && i2 < 0; ++i) {
    const GridPoint& a = pts[i0];
    const GridPoint& b = pts[i1];
    const GridPoint& c = pts[i];
    const std::int64_t ux = b[0] - a[0], uy = b[1] - a[1], uz = b[2] - a[2];
    const std::int64_t vx = c[0] - a[0], vy = c[1] - a[1], vz = c[2] - a[2];
    if (uy * vz - uz * vy != 0 || uz * vx - ux * vz != 0 || ux * vy - uy * vx != 0) i2 = i;
  }
  NUDGE_CHECK(i2 >= 0, "convexHull: points are collinear");
  for (int i = 1; i < n && i3 < 0; ++i) {
    if (orient(pts[i0], pts[i1], pts[i2], pts[i]) != 0) i3 = i;
  }
  NUDGE_CHECK(i3 >= 0, "convexHull: points are coplanar");
  const std::array<int, 4> tet = {i0, i1, i2, i3};
  for (int k = 0; k < 4; ++k) {
    std::array<int, 3> f{};
    int m = 0;
    for (int j = 0; j < 4; ++j) {
      if (j != k) f[m++] = tet[j];
    }
    if (orient(pts[f[0]], pts[f[1]], pts[f[2]], pts[tet[k]]) > 0) std::swap(f[1], f[2]);
    faces.push_back(makeFace(f[0], f[1], f[2]));
  }
  // Puts point i into the outside set of the first live face from `first_face` on that it lies
  // above; false when there is none (the point is inside or on the hull so far).
  const auto assign = [&](int i, std::size_t first_face) {
    for (std::size_t k = first_face; k < faces.size(); ++k) {
      if (faces[k].alive && above(faces[k], i)) {
        faces[k].outside.push_back(i);
        return true;
      }
    }
    return false;
  };
  for (int i = 0; i < n; ++i) {
    if (std::find(tet.begin(), tet.end(), i) == tet.end()) assign(i, 0);
  }

  // Grow: add the farthest outside point of the first face that has one, replace the faces it
  // sees by a cone from the horizon to it, and hand their outside points to the new faces.
  for (;;) {
    int fi = -1;
    for (std::size_t k = 0; k < faces.size() && fi < 0; ++k) {
      if (faces[k].alive && !faces[k].outside.empty()) fi = static_cast<int>(k);
    }
    if (fi < 0) break;
    int q = faces[fi].outside.front();
    for (int i : faces[fi].outside) {
      if (distance(faces[fi], i) > distance(faces[fi], q)) q = i;
    }
    std::vector<int> visible;
    for (std::size_t k = 0; k < faces.size(); ++k) {
      if (faces[k].alive && above(faces[k], q)) visible.push_back(static_cast<int>(k));
    }
    std::vector<std::pair<int, int>> edges;
    for (int k : visible) {
      for (int e = 0; e < 3; ++e) edges.emplace_back(faces[k].v[e], faces[k].v[(e + 1) % 3]);
    }
    std::sort(edges.begin(), edges.end());
    std::vector<int> orphans;
    for (int k : visible) {
      faces[k].alive = false;
      for (int i : faces[k].outside) {
        if (i != q) orphans.push_back(i);
      }
      faces[k].outside.clear();
    }
    const std::size_t first_new = faces.size();
    for (const auto& [a, b] : edges) {
      if (!std::binary_search(edges.begin(), edges.end(), std::pair{b, a}))
        faces.push_back(makeFace(a, b, q));
    }
    // New faces first; then the old ones, for a point that was also above a face that q does
    // not see (cheap at these sizes, and it makes the final check hold by construction).
    for (int i : orphans) {
      if (!assign(i, first_new)) assign(i, 0);
    }
  }

  // Compact to a mesh of the used vertices and check it exactly.
  TriangleMesh hull;
  std::vector<int> remap(static_cast<std::size_t>(n), -1);
  for (const auto& f : faces) {
    if (!f.alive) continue;
    Eigen::Vector3i tri;
    for (int k = 0; k < 3; ++k) {
      int& r = remap[static_cast<std::size_t>(f.v[k])];
      if (r < 0) {
        r = static_cast<int>(hull.vertices.size());
        hull.vertices.push_back(toVec(f.v[k]));
      }
      tri[k] = r;
    }
    hull.faces.push_back(tri);
  }
  NUDGE_CHECK(isClosed(hull) && signedVolume(hull) > 0,
              "convexHull: result is not a closed, outward hull (internal error)");
  for (const auto& f : faces) {
    if (!f.alive) continue;
    for (int i = 0; i < n; ++i) {
      NUDGE_CHECK(!above(f, i), "convexHull: point outside the hull (internal error)");
    }
  }
  return hull;
}

// =============================================================================================
// Meshes from rings: generalised lathes (surfaces of revolution with a circle or rounded-rectangle
// cross-section) and swept tubes share one builder.

/// A closed surface as a sequence of rings of K points each (or single points: poles) with a
/// texture coordinate per point. Consecutive rings are joined by quads, a pole by a fan. Rings
/// must run counter-clockwise about the direction in which the sequence advances, so that the
/// faces are wound outward (see stripMesh).
struct RingStrip {
  std::vector<std::vector<Vector3d>> rings;
  std::vector<std::vector<Vector2d>> uvs;
};

/// Appends the faces of `strip` to `mesh`. With ring points CCW about the advance direction T
/// (ring tangent φ, advance T), the triangle (a, a+1, next a+1) has normal φ × T, which points
/// away from the enclosed volume: outward.
void appendStrip(const RingStrip& strip, TriangleMesh& mesh) {
  std::vector<int> start;
  for (std::size_t j = 0; j < strip.rings.size(); ++j) {
    start.push_back(static_cast<int>(mesh.vertices.size()));
    for (std::size_t k = 0; k < strip.rings[j].size(); ++k) {
      mesh.vertices.push_back(strip.rings[j][k]);
      mesh.uvs.push_back(strip.uvs[j][k]);
    }
  }
  for (std::size_t j = 0; j + 1 < strip.rings.size(); ++j) {
    const int na = static_cast<int>(strip.rings[j].size());
    const int nb = static_cast<int>(strip.rings[j + 1].size());
    NUDGE_CHECK(na > 1 || nb > 1, "appendStrip: two consecutive poles (internal error)");
    const int a0 = start[j], b0 = start[j + 1];
    const int kk = std::max(na, nb);
    for (int k = 0; k < kk; ++k) {
      const int k1 = (k + 1) % kk;
      if (na == 1) {
        mesh.faces.emplace_back(a0, b0 + k1, b0 + k);
      } else if (nb == 1) {
        mesh.faces.emplace_back(a0 + k, a0 + k1, b0);
      } else {
        mesh.faces.emplace_back(a0 + k, a0 + k1, b0 + k1);
        mesh.faces.emplace_back(a0 + k, b0 + k1, b0 + k);
      }
    }
  }
}

/// A cross-section: base points P_k with outward unit normals n_k and a perimeter parameter
/// t_k in [0, 1), counter-clockwise seen from +z. A ring at offset o and scale s is
/// s (P_k + o n_k): for a circle P_k = 0 and o is the radius; for a rounded rectangle o ≤ 0
/// insets it, keeping the straight sides' lengths and shrinking only the corner radius.
struct Section {
  std::vector<Vector2d> p, n;
  std::vector<double> t;
};

Section circleSection(int segments) {
  Section s;
  for (int k = 0; k < segments; ++k) {
    const double a = 2 * M_PI * k / segments;
    s.p.emplace_back(0, 0);
    s.n.emplace_back(std::cos(a), std::sin(a));
    s.t.push_back(static_cast<double>(k) / segments);
  }
  return s;
}

/// Rounded rectangle of half extents hx, hy and corner radius rc, with `corner_segments` per
/// quarter arc and straight sides cut into pieces no longer than max_edge.
Section roundedRectSection(double hx, double hy, double rc, int corner_segments, double max_edge) {
  Section s;
  const std::array<Vector2d, 4> centres = {
      Vector2d(hx - rc, hy - rc), Vector2d(-(hx - rc), hy - rc), Vector2d(-(hx - rc), -(hy - rc)),
      Vector2d(hx - rc, -(hy - rc))};
  // Start at the middle of the +x side and go CCW: up the +x side, corner (+,+), -x... .
  std::vector<std::pair<Vector2d, Vector2d>> pn;
  const auto side = [&](const Vector2d& from, const Vector2d& to, const Vector2d& normal,
                        bool incl_end) {
    const int pieces = std::max(1, static_cast<int>(std::ceil((to - from).norm() / max_edge)));
    for (int i = 0; i < pieces + (incl_end ? 1 : 0); ++i) {
      pn.emplace_back(from + (to - from) * (static_cast<double>(i) / pieces), normal);
    }
  };
  const auto corner = [&](int c, double a0) {
    for (int i = 0; i < corner_segments;
         ++i) {  // arc start included, arc end is the next side's start
      const double a = a0 + 0.5 * M_PI * i / corner_segments;
      const Vector2d nrm(std::cos(a), std::sin(a));
      pn.emplace_back(centres[c] + rc * nrm, nrm);
    }
  };
  side(Vector2d(hx, 0), Vector2d(hx, hy - rc), Vector2d(1, 0), false);
  corner(0, 0);
  side(Vector2d(hx - rc, hy), Vector2d(-(hx - rc), hy), Vector2d(0, 1), false);
  corner(1, 0.5 * M_PI);
  side(Vector2d(-hx, hy - rc), Vector2d(-hx, -(hy - rc)), Vector2d(-1, 0), false);
  corner(2, M_PI);
  side(Vector2d(-(hx - rc), -hy), Vector2d(hx - rc, -hy), Vector2d(0, -1), false);
  corner(3, 1.5 * M_PI);
  side(Vector2d(hx, -(hy - rc)), Vector2d(hx, 0), Vector2d(1, 0), false);
  // Perimeter parameter by arc length of the base curve.
  double total = 0;
  std::vector<double> len = {0};
  for (std::size_t i = 1; i <= pn.size(); ++i) {
    total += (pn[i % pn.size()].first - pn[i - 1].first).norm();
    len.push_back(total);
  }
  for (std::size_t i = 0; i < pn.size(); ++i) {
    s.p.push_back(pn[i].first);
    s.n.push_back(pn[i].second);
    s.t.push_back(len[i] / total);
  }
  return s;
}

/// One station of a lathe profile: the ring s (P + o n) at height z, or a pole on the axis.
struct Station {
  double scale;
  double offset;
  double z;
  bool pole;
};

Station ring(double offset, double z, double scale = 1.0) { return {scale, offset, z, false}; }
Station pole(double z) { return {0.0, 0.0, z, true}; }

/// Texture u from the perimeter parameter: a triangle wave (0 → 1 → 0 around the object), so
/// that the welded seam needs no duplicated vertices and the mesh stays closed. The texture is
/// therefore mirrored on the back half.
double triangleWave(double t) { return 1.0 - std::abs(2.0 * (t - std::floor(t)) - 1.0); }

/// A closed surface of revolution (generalised: any Section) through `stations`, which must
/// start and end with a pole and run bottom → outside → top (→ inside, for open vessels), i.e.
/// with the material on the left in the (r, z) half plane. Texture v runs from v0 to v1 with the
/// mean arc length; `v_of_station` receives each station's v.
void appendLathe(const Section& sec, const std::vector<Station>& stations, double v0, double v1,
                 TriangleMesh& mesh, std::vector<double>* v_of_station = nullptr) {
  NUDGE_CHECK(stations.size() >= 3 && stations.front().pole && stations.back().pole,
              "appendLathe: profile must start and end at a pole (internal error)");
  const std::size_t kk = sec.p.size();
  RingStrip strip;
  for (const auto& st : stations) {
    std::vector<Vector3d> r;
    if (st.pole) {
      r.emplace_back(0, 0, st.z);
    } else {
      for (std::size_t k = 0; k < kk; ++k) {
        const Vector2d xy = st.scale * (sec.p[k] + st.offset * sec.n[k]);
        r.emplace_back(xy.x(), xy.y(), st.z);
      }
    }
    strip.rings.push_back(r);
  }
  // Mean arc length between consecutive stations (over the ring's points).
  std::vector<double> s_acc = {0};
  for (std::size_t j = 1; j < strip.rings.size(); ++j) {
    const auto& a = strip.rings[j - 1];
    const auto& b = strip.rings[j];
    double sum = 0;
    for (std::size_t k = 0; k < kk; ++k)
      sum += (a[std::min(k, a.size() - 1)] - b[std::min(k, b.size() - 1)]).norm();
    s_acc.push_back(s_acc.back() + sum / static_cast<double>(kk));
  }
  for (std::size_t j = 0; j < strip.rings.size(); ++j) {
    const double v = v0 + (v1 - v0) * s_acc[j] / s_acc.back();
    if (v_of_station) v_of_station->push_back(v);
    std::vector<Vector2d> uv;
    if (stations[j].pole) {
      uv.emplace_back(0.5, v);
    } else {
      for (std::size_t k = 0; k < kk; ++k) uv.emplace_back(triangleWave(sec.t[k]), v);
    }
    strip.uvs.push_back(uv);
  }
  appendStrip(strip, mesh);
}

/// Adds the stations of a circular arc in the (r, z) half plane, centre c and radius rad, from
/// angle a0 to a1 (radians from +r towards +z), excluding the start (already in the profile).
void arcTo(std::vector<Station>& st, const Vector2d& c, double rad, double a0, double a1,
           int segments) {
  for (int i = 1; i <= segments; ++i) {
    const double a = a0 + (a1 - a0) * i / segments;
    st.push_back(ring(c.x() + rad * std::cos(a), c.y() + rad * std::sin(a)));
  }
}

/// Points of a (coarse) lathe for a collision hull: every non-pole station's ring, sampled at
/// the points of `sec` (poles are skipped; the hull does not need them).
std::vector<Vector3d> lathePoints(const Section& sec, const std::vector<Station>& stations) {
  std::vector<Vector3d> pts;
  for (const auto& st : stations) {
    if (st.pole) continue;
    for (std::size_t k = 0; k < sec.p.size(); ++k) {
      const Vector2d xy = st.scale * (sec.p[k] + st.offset * sec.n[k]);
      pts.emplace_back(xy.x(), xy.y(), st.z);
    }
  }
  return pts;
}

/// Profile points (r, z) swept over `angles` about the z axis.
std::vector<Vector3d> sweptPoints(const std::vector<Vector2d>& rz,
                                  const std::vector<double>& angles) {
  std::vector<Vector3d> pts;
  for (const auto& p : rz) {
    for (double a : angles) pts.emplace_back(p.x() * std::cos(a), p.x() * std::sin(a), p.y());
  }
  return pts;
}

/// `samples` (≥ 2) angles evenly spaced from a0 to a1, both included.
std::vector<double> angleSamples(double a0, double a1, int samples) {
  std::vector<double> out;
  for (int i = 0; i < samples; ++i) out.push_back(a0 + (a1 - a0) * i / (samples - 1));
  return out;
}

// =============================================================================================
// Object kinds

enum class Kind { kBox, kCan, kBall, kBottle, kBowl, kMug };
constexpr std::array<Kind, 6> kAllKinds = {Kind::kBox,    Kind::kCan,  Kind::kBall,
                                           Kind::kBottle, Kind::kBowl, Kind::kMug};

const char* kindName(Kind k) {
  switch (k) {
    case Kind::kBox:
      return "box";
    case Kind::kCan:
      return "can";
    case Kind::kBall:
      return "ball";
    case Kind::kBottle:
      return "bottle";
    case Kind::kBowl:
      return "bowl";
    case Kind::kMug:
      return "mug";
  }
  return "object";
}

/// Where the texture's regions lie in v, so that the pattern lands where it reads naturally.
struct TextureLayout {
  double side_v0 = kPlainStripV;  ///< outer side wall: where label patches go
  double side_v1 = 1.0;
  double top_v0 = 2.0;  ///< from here up: lid, cap or vessel interior (2 = none)
  enum class Top { kNone, kMetal, kInner, kCap } top = Top::kNone;
};

/// Geometry of one object before it is written: the visual mesh with uvs, the point sets whose
/// hulls are the collision pieces, the texture layout and the (effective) density.
struct ObjectModel {
  Kind kind;
  TriangleMesh visual;
  std::vector<std::vector<Vector3d>> collision_points;
  TextureLayout layout;
  double density_kg_m3 = 500;
};

constexpr double kMm = 1e-3;
constexpr double kCm = 1e-2;
constexpr int kRound = 64;  // visual segments around a round object: < 0.1 % radius error

ObjectModel makeBox(Rng& rng) {
  ObjectModel m{Kind::kBox, {}, {}, {}, rng.uniform(150, 450)};  // cardboard with contents
  // One side at most 9 cm so that a 10 cm gripper can hold the box across it.
  const double a = rng.uniform(3.5, 9.0) * kCm;
  const double b = rng.uniform(std::max(a, 5 * kCm), 16 * kCm);
  const double h = rng.uniform(4 * kCm, std::min(22 * kCm, 2.5 * b + 2 * kCm));
  const bool swap = rng.uniform() < 0.5;
  const double hx = 0.5 * (swap ? b : a), hy = 0.5 * (swap ? a : b);
  const double rc = rng.uniform(1.5, std::min(6.0, 0.25 * a / kMm)) * kMm;  // vertical edges
  const double rf = rng.uniform(1.0, 0.75 * rc / kMm) * kMm;                // horizontal edges
  // Profile: bottom cap (scaled insets), fillet, side, fillet, top cap.
  const auto profile = [&](int fillet_segments, bool caps) {
    std::vector<Station> st = {pole(0)};
    if (caps) {
      st.push_back(ring(-rf, 0, 1.0 / 3));
      st.push_back(ring(-rf, 0, 2.0 / 3));
    }
    for (int i = 0; i <= fillet_segments; ++i) {
      const double phi = 0.5 * M_PI * i / fillet_segments;
      st.push_back(ring(-rf * (1 - std::sin(phi)), rf * (1 - std::cos(phi))));
    }
    for (int i = fillet_segments; i >= 0; --i) {
      const double phi = 0.5 * M_PI * i / fillet_segments;
      st.push_back(ring(-rf * (1 - std::sin(phi)), h - rf * (1 - std::cos(phi))));
    }
    if (caps) {
      st.push_back(ring(-rf, h, 2.0 / 3));
      st.push_back(ring(-rf, h, 1.0 / 3));
    }
    st.push_back(pole(h));
    return st;
  };
  std::vector<double> v;
  const auto st = profile(4, true);
  appendLathe(roundedRectSection(hx, hy, rc, 6, 2 * kCm), st, kPlainStripV, 1.0, m.visual, &v);
  m.layout.side_v0 = v[7];  // after the bottom fillet
  m.layout.side_v1 = v[8];  // before the top fillet
  m.collision_points.push_back(
      lathePoints(roundedRectSection(hx, hy, rc, 2, 1.0), profile(2, false)));
  return m;
}

ObjectModel makeCan(Rng& rng) {
  ObjectModel m{Kind::kCan, {}, {}, {}, rng.uniform(500, 1000)};  // filled tins
  const double r = rng.uniform(2.5, 4.75) * kCm;
  const double h = rng.uniform(std::max(4 * kCm, r), std::min(18 * kCm, 5 * r));
  const double f = rng.uniform(1.5, 4.0) * kMm;
  const auto profile = [&](int fs, bool caps) {
    std::vector<Station> st = {pole(0)};
    if (caps) {
      st.push_back(ring((r - f) / 3, 0));
      st.push_back(ring(2 * (r - f) / 3, 0));
    }
    st.push_back(ring(r - f, 0));
    arcTo(st, {r - f, f}, f, -0.5 * M_PI, 0, fs);
    st.push_back(ring(r, h - f));
    arcTo(st, {r - f, h - f}, f, 0, 0.5 * M_PI, fs);
    if (caps) {
      st.push_back(ring(2 * (r - f) / 3, h));
      st.push_back(ring((r - f) / 3, h));
    }
    st.push_back(pole(h));
    return st;
  };
  std::vector<double> v;
  appendLathe(circleSection(kRound), profile(4, true), kPlainStripV, 1.0, m.visual, &v);
  m.layout.side_v0 = v[7];  // (r, f): after the bottom fillet
  m.layout.side_v1 = v[8];  // (r, h - f): before the top fillet
  m.layout.top_v0 = v[10];  // the lid colour starts halfway round the top edge
  m.layout.top = rng.uniform() < 0.6 ? TextureLayout::Top::kMetal : TextureLayout::Top::kNone;
  m.collision_points.push_back(lathePoints(circleSection(32), profile(2, false)));
  return m;
}

ObjectModel makeBall(Rng& rng) {
  ObjectModel m{Kind::kBall, {}, {}, {}, rng.uniform(300, 900)};  // tennis ball to baseball
  const double r = rng.uniform(2.0, 4.75) * kCm;
  const auto profile = [&](int segments) {
    std::vector<Station> st = {pole(0)};
    arcTo(st, {0, r}, r, -0.5 * M_PI, 0.5 * M_PI, segments);
    st.back() = pole(2 * r);
    return st;
  };
  appendLathe(circleSection(kRound), profile(32), kPlainStripV, 1.0, m.visual);
  m.layout.side_v0 = 0.3;
  m.layout.side_v1 = 0.8;
  // 24 × 16 segments: the inscribed polyhedron lies within 0.9 % of the radius (≤ 0.4 mm).
  auto coarse = profile(16);
  coarse.front() = ring(0, 0);  // lathePoints skips poles; keep both as single points
  coarse.back() = ring(0, 2 * r);
  m.collision_points.push_back(lathePoints(circleSection(24), coarse));
  return m;
}

ObjectModel makeBottle(Rng& rng) {
  ObjectModel m{Kind::kBottle, {}, {}, {}, rng.uniform(300, 800)};  // partly filled
  const double rb = rng.uniform(2.5, 4.5) * kCm;
  const double rn = rng.uniform(0.9, 1.6) * kCm;
  const double rc = rn + rng.uniform(1.0, 3.0) * kMm;
  const double hc = rng.uniform(1.2, 2.5) * kCm;
  const double hn = rng.uniform(1.5, 4.0) * kCm;
  const double hs = rng.uniform(std::max(2.5 * kCm, 1.2 * (rb - rn)), 5.5 * kCm);
  const double hb = std::min(rng.uniform(6, 14) * kCm, 22 * kCm - hc - hn - hs);
  const double f = rng.uniform(3.0, 6.0) * kMm;
  const double e = 0.8 * kMm, fc = 2.0 * kMm;  // small cap roundings, for smooth shading
  const double z_neck = hb + hs, z_cap = z_neck + hn, h = z_cap + hc;
  // Shoulder: r = rn + (rb - rn)(1 + cos πτ)/2, flat at both ends; concave in r(z) up to τ = ½.
  const auto shoulder = [&](double tau) {
    return Vector2d(rn + (rb - rn) * 0.5 * (1 + std::cos(M_PI * tau)), hb + hs * tau);
  };
  std::vector<Station> st = {pole(0), ring((rb - f) / 3, 0), ring(2 * (rb - f) / 3, 0),
                             ring(rb - f, 0)};
  arcTo(st, {rb - f, f}, f, -0.5 * M_PI, 0, 4);
  const std::size_t side_start = st.size() - 1;
  st.push_back(ring(rb, hb));
  const std::size_t side_end = st.size() - 1;
  for (int i = 1; i <= 12; ++i) {
    const Vector2d p = shoulder(i / 12.0);
    st.push_back(ring(p.x(), p.y()));
  }
  st.push_back(ring(rn, z_cap));
  const std::size_t cap_start = st.size();
  st.push_back(ring(rc - e, z_cap));
  arcTo(st, {rc - e, z_cap + e}, e, -0.5 * M_PI, 0, 2);
  st.push_back(ring(rc, h - fc));
  arcTo(st, {rc - fc, h - fc}, fc, 0, 0.5 * M_PI, 3);
  st.push_back(ring(2 * (rc - fc) / 3, h));
  st.push_back(ring((rc - fc) / 3, h));
  st.push_back(pole(h));
  std::vector<double> v;
  appendLathe(circleSection(kRound), st, kPlainStripV, 1.0, m.visual, &v);
  m.layout.side_v0 = v[side_start];
  m.layout.side_v1 = v[side_end];
  m.layout.top_v0 = v[cap_start - 1];  // the cap's colour starts at the top of the neck
  m.layout.top = TextureLayout::Top::kCap;
  // Collision: body up to the shoulder's inflection, upper shoulder + neck, cap.
  const auto ang = angleSamples(0, 2 * M_PI * 31 / 32, 32);
  std::vector<Vector2d> body = {{rb - f, 0}};
  for (int i = 1; i <= 2; ++i) {
    const double a = -0.5 * M_PI + 0.5 * M_PI * i / 2;
    body.emplace_back(rb - f + f * std::cos(a), f + f * std::sin(a));
  }
  for (double tau : {0.0, 0.2, 0.35, 0.5}) body.push_back(shoulder(tau));
  m.collision_points.push_back(sweptPoints(body, ang));
  std::vector<Vector2d> neck;
  for (double tau : {0.5, 0.7, 0.85, 1.0}) neck.push_back(shoulder(tau));
  neck.emplace_back(rn, z_cap);
  m.collision_points.push_back(sweptPoints(neck, ang));
  const std::vector<Vector2d> cap = {
      {rc - e, z_cap},
      {rc, z_cap + e},
      {rc, h - fc},
      {rc - fc + fc * std::cos(M_PI / 4), h - fc + fc * std::sin(M_PI / 4)},
      {rc - fc, h}};
  m.collision_points.push_back(sweptPoints(cap, ang));
  return m;
}

ObjectModel makeBowl(Rng& rng) {
  const bool ceramic = rng.uniform() < 0.6;
  ObjectModel m{
      Kind::kBowl, {}, {}, {}, ceramic ? rng.uniform(2000, 2400) : rng.uniform(900, 1200)};
  const double big_r = rng.uniform(5.5, 9.0) * kCm;         // rim, outer
  const double h = rng.uniform(0.45, 0.75) * big_r;         // keeps the wall's curvature > wall
  const double w = rng.uniform(3.0, 5.5) * kMm;             // wall thickness
  const double rb = rng.uniform(0.35, 0.55) * big_r;        // flat bottom
  const double phi_max = rng.uniform(60, 80) * M_PI / 180;  // wall angle at the rim
  // Outer wall: an elliptic arc E(φ) from (rb, 0), horizontal there, to (R, h).
  const double ea = (big_r - rb) / std::sin(phi_max), eb = h / (1 - std::cos(phi_max));
  const auto outer = [&](double phi) {
    return Vector2d(rb + ea * std::sin(phi), eb * (1 - std::cos(phi)));
  };
  const auto out_normal = [&](double phi) {
    return Vector2d(eb * std::sin(phi), -ea * std::cos(phi)).normalized();
  };
  const auto inner = [&](double phi) { return Vector2d(outer(phi) - w * out_normal(phi)); };
  const Vector2d rim_c = outer(phi_max) - 0.5 * w * out_normal(phi_max);
  const Vector2d tangent = Vector2d(ea * std::cos(phi_max), eb * std::sin(phi_max)).normalized();
  const auto rim = [&](double psi) {
    return Vector2d(rim_c +
                    0.5 * w * (std::cos(psi) * out_normal(phi_max) + std::sin(psi) * tangent));
  };
  constexpr int kWall = 16, kRim = 8;
  std::vector<Station> st = {pole(0), ring(rb / 3, 0), ring(2 * rb / 3, 0)};
  for (int i = 0; i <= kWall; ++i) {
    const Vector2d p = outer(phi_max * i / kWall);
    st.push_back(ring(p.x(), p.y()));
  }
  const std::size_t rim_start = st.size() - 1;
  for (int i = 1; i < kRim; ++i) {
    const Vector2d p = rim(M_PI * i / kRim);
    st.push_back(ring(p.x(), p.y()));
  }
  for (int i = kWall; i >= 0; --i) {
    const Vector2d p = inner(phi_max * i / kWall);
    st.push_back(ring(p.x(), p.y()));
  }
  st.push_back(ring(2 * rb / 3, w));
  st.push_back(ring(rb / 3, w));
  st.push_back(pole(w));
  std::vector<double> v;
  appendLathe(circleSection(kRound), st, kPlainStripV, 1.0, m.visual, &v);
  m.layout.side_v0 = v[3 + kWall / 4];
  m.layout.side_v1 = v[rim_start];
  m.layout.top_v0 = v[rim_start];
  m.layout.top = rng.uniform() < 0.5 ? TextureLayout::Top::kInner : TextureLayout::Top::kNone;
  // Collision: a bottom disc, then 12 wedges × 2 wall segments (the top one with the rim).
  m.collision_points.push_back(
      sweptPoints({{rb, 0}, {rb, w}}, angleSamples(0, 2 * M_PI * 31 / 32, 32)));
  constexpr int kWedges = 12, kSegments = 2;  // 25 pieces: few enough contact rows in a heap
  for (int s = 0; s < kSegments; ++s) {
    std::vector<Vector2d> rz;
    const double pa = phi_max * s / kSegments, pb = phi_max * (s + 1) / kSegments;
    for (int i = 0; i <= 2; ++i) rz.push_back(outer(pa + (pb - pa) * i / 2));
    rz.push_back(inner(pa));
    rz.push_back(inner(pb));
    if (s == kSegments - 1) {
      for (int i = 1; i < 4; ++i) rz.push_back(rim(M_PI * i / 4));
    }
    for (int k = 0; k < kWedges; ++k) {
      const double a0 = 2 * M_PI * k / kWedges, a1 = 2 * M_PI * (k + 1) / kWedges;
      m.collision_points.push_back(sweptPoints(rz, angleSamples(a0, a1, 3)));
    }
  }
  return m;
}

ObjectModel makeMug(Rng& rng) {
  ObjectModel m{Kind::kMug, {}, {}, {}, rng.uniform(1800, 2400)};  // ceramic
  const double ro = rng.uniform(3.5, 4.75) * kCm;  // ≤ 9.5 cm across: fits a 10 cm gripper
  const double h = rng.uniform(8.0, 11.0) * kCm;
  const double w = rng.uniform(3.5, 6.0) * kMm;
  const double tb = rng.uniform(5.0, 9.0) * kMm;
  const double fo = rng.uniform(2.0, std::min(4.0, tb / kMm - 1.0)) * kMm;
  const double fi = rng.uniform(3.0, 6.0) * kMm;
  const double ri = ro - w;
  std::vector<Station> st = {pole(0), ring((ro - fo) / 3, 0), ring(2 * (ro - fo) / 3, 0),
                             ring(ro - fo, 0)};
  arcTo(st, {ro - fo, fo}, fo, -0.5 * M_PI, 0, 4);
  const std::size_t side_start = st.size() - 1;
  st.push_back(ring(ro, h - 0.5 * w));
  const std::size_t rim_start = st.size() - 1;
  arcTo(st, {ro - 0.5 * w, h - 0.5 * w}, 0.5 * w, 0, M_PI, 8);
  st.push_back(ring(ri, tb + fi));
  arcTo(st, {ri - fi, tb + fi}, fi, 0, -0.5 * M_PI, 4);
  st.push_back(ring(2 * (ri - fi) / 3, tb));
  st.push_back(ring((ri - fi) / 3, tb));
  st.push_back(pole(tb));
  std::vector<double> v;
  appendLathe(circleSection(kRound), st, kPlainStripV, 1.0, m.visual, &v);
  m.layout.side_v0 = v[side_start];
  m.layout.side_v1 = v[rim_start];
  m.layout.top_v0 = v[rim_start];
  m.layout.top = rng.uniform() < 0.6 ? TextureLayout::Top::kInner : TextureLayout::Top::kNone;

  // Handle: a tube of elliptic cross-section (tn in the handle plane, tw across) swept along a
  // half ellipse in the x–z plane whose ends sit 2 mm inside the outer wall, so the tube fuses
  // with the wall without reaching the mug's inside.
  const double reach = rng.uniform(2.2, 3.2) * kCm;
  const double tn = rng.uniform(3.5, 5.0) * kMm;
  const double tw = rng.uniform(4.0, 7.0) * kMm;
  double hb = rng.uniform(0.28, 0.36) * h;  // half height of the centre line
  const double z_lo = tb + 2 * kMm + tn, z_hi = h - w - 2 * kMm - tn;
  hb = std::min(hb, 0.5 * (z_hi - z_lo));
  const double zc = std::clamp(0.5 * h + rng.uniform(-0.03, 0.05) * h, z_lo + hb, z_hi - hb);
  const double x0 = ro - 2 * kMm;
  const auto centre = [&](double s) {
    return Vector3d(x0 + reach * std::cos(s), 0, zc + hb * std::sin(s));
  };
  // Sweep from the top attachment (s = π/2) down to the bottom one (s = -π/2).
  constexpr int kSweep = 32, kTube = 16;
  RingStrip tube;
  const Vector3d bin(0, 1, 0);
  for (int i = -1; i <= kSweep + 1; ++i) {
    const int ic = std::clamp(i, 0, kSweep);
    const double s = 0.5 * M_PI - M_PI * ic / kSweep;
    const Vector3d c = centre(s);
    const double vv = kPlainStripV * (0.1 + 0.8 * ic / kSweep);
    if (i < 0 || i > kSweep) {  // end caps: poles at the end centres
      tube.rings.push_back({c});
      tube.uvs.push_back({Vector2d(0.5, vv)});
      continue;
    }
    const Vector3d tangent3 =
        Vector3d(reach * std::sin(s), 0, -hb * std::cos(s)).normalized();  // d/di
    const Vector3d nrm = bin.cross(tangent3);
    std::vector<Vector3d> r;
    std::vector<Vector2d> uv;
    for (int k = 0; k < kTube; ++k) {
      const double a = 2 * M_PI * k / kTube;
      r.push_back(c + tn * std::cos(a) * nrm + tw * std::sin(a) * bin);
      uv.emplace_back(triangleWave(static_cast<double>(k) / kTube), vv);
    }
    tube.rings.push_back(r);
    tube.uvs.push_back(uv);
  }
  appendStrip(tube, m.visual);

  // Collision: bottom, 16 wall wedges (with the rim), 4 handle segments.
  std::vector<Vector2d> bottom = {{ro - fo, 0}};
  for (int i = 1; i <= 2; ++i) {
    const double a = -0.5 * M_PI + 0.25 * M_PI * i;
    bottom.emplace_back(ro - fo + fo * std::cos(a), fo + fo * std::sin(a));
  }
  bottom.emplace_back(ro, tb);
  m.collision_points.push_back(sweptPoints(bottom, angleSamples(0, 2 * M_PI * 31 / 32, 32)));
  std::vector<Vector2d> wall = {{ri, tb}, {ro, tb}};
  for (int i = 0; i <= 4; ++i) {
    const double a = M_PI * i / 4;
    wall.emplace_back(ro - 0.5 * w + 0.5 * w * std::cos(a), h - 0.5 * w + 0.5 * w * std::sin(a));
  }
  constexpr int kWedges = 12;
  for (int k = 0; k < kWedges; ++k) {
    m.collision_points.push_back(
        sweptPoints(wall, angleSamples(2 * M_PI * k / kWedges, 2 * M_PI * (k + 1) / kWedges, 3)));
  }
  constexpr int kHandlePieces = 4;
  for (int p = 0; p < kHandlePieces; ++p) {
    std::vector<Vector3d> pts;
    for (int i = 0; i <= 2; ++i) {
      const double s = 0.5 * M_PI - M_PI * (p + 0.5 * i) / kHandlePieces;
      const Vector3d c = centre(s);
      const Vector3d tangent3 = Vector3d(reach * std::sin(s), 0, -hb * std::cos(s)).normalized();
      const Vector3d nrm = bin.cross(tangent3);
      for (int k = 0; k < 12; ++k) {
        const double a = 2 * M_PI * k / 12;
        pts.push_back(c + tn * std::cos(a) * nrm + tw * std::sin(a) * bin);
      }
    }
    m.collision_points.push_back(pts);
  }
  return m;
}

ObjectModel makeModel(Kind kind, Rng& rng) {
  switch (kind) {
    case Kind::kBox:
      return makeBox(rng);
    case Kind::kCan:
      return makeCan(rng);
    case Kind::kBall:
      return makeBall(rng);
    case Kind::kBottle:
      return makeBottle(rng);
    case Kind::kBowl:
      return makeBowl(rng);
    case Kind::kMug:
      return makeMug(rng);
  }
  NUDGE_FAIL("procedural objects: unknown kind");
}

// =============================================================================================
// Textures

cv::Vec3b hsvColour(double h_deg, double s, double v) {
  cv::Mat hsv(1, 1, CV_8UC3, cv::Scalar(std::fmod(h_deg + 360, 360) / 2, s * 255, v * 255));
  cv::Mat bgr;
  cv::cvtColor(hsv, bgr, cv::COLOR_HSV2BGR);
  return bgr.at<cv::Vec3b>(0, 0);
}

/// The object's palette: a saturated base, a contrasting second colour, a light or dark ink.
struct Palette {
  double hue;
  bool neutral;
  cv::Vec3b base, second, ink, paper;
};

Palette drawPalette(Rng& rng) {
  Palette p{};
  p.hue = rng.uniform(0, 360);
  p.neutral = rng.uniform() < 0.12;  // some white or black objects, always with a coloured pattern
  if (p.neutral) {
    p.base = rng.uniform() < 0.5 ? hsvColour(p.hue, 0.05, 0.92) : hsvColour(p.hue, 0.1, 0.15);
  } else {
    p.base = hsvColour(p.hue, rng.uniform(0.6, 0.95), rng.uniform(0.5, 0.95));
  }
  p.second = hsvColour(p.hue + rng.uniform(90, 270), rng.uniform(0.6, 1.0), rng.uniform(0.55, 1.0));
  p.ink = rng.uniform() < 0.7 ? hsvColour(0, 0, 0.08) : hsvColour(p.hue + 180, 0.8, 0.5);
  // A neutral object's labels are printed on the saturated second colour, so that every object
  // shows some saturated colour for colour segmentation.
  p.paper = !p.neutral && rng.uniform() < 0.6 ? hsvColour(p.hue, 0.05, 0.95) : p.second;
  return p;
}

const char* colourName(const Palette& p) {
  if (p.neutral) return p.base[0] > 128 ? "white" : "black";
  const double h = p.hue;
  if (h < 15 || h >= 340) return "red";
  if (h < 40) return "orange";
  if (h < 70) return "yellow";
  if (h < 160) return "green";
  if (h < 200) return "cyan";
  if (h < 260) return "blue";
  if (h < 290) return "purple";
  return "magenta";
}

int rowOfV(double v) {
  return std::clamp(static_cast<int>(std::lround((1.0 - v) * kTextureSizePx)), 0, kTextureSizePx);
}

/// A printed label: a paper-coloured rectangle with lines of word-like marks and a shape.
void drawLabel(cv::Mat& img, const cv::Rect& r, const Palette& pal, Rng& rng) {
  cv::rectangle(img, r, cv::Scalar(pal.paper), cv::FILLED);
  const int margin = std::max(2, r.height / 10);
  // A logo-like shape on one side.
  const int s = std::max(4, std::min(r.width / 4, r.height - 2 * margin));
  const cv::Point c(r.x + margin + s / 2, r.y + r.height / 2);
  const cv::Scalar logo(rng.uniform() < 0.5 ? pal.base : pal.ink);
  switch (rng.index(3)) {
    case 0:
      cv::circle(img, c, s / 2, logo, cv::FILLED, cv::LINE_AA);
      break;
    case 1:
      cv::rectangle(img, cv::Rect(c.x - s / 2, c.y - s / 2, s, s), logo, cv::FILLED);
      break;
    default: {
      const std::vector<cv::Point> tri = {
          {c.x - s / 2, c.y + s / 2}, {c.x + s / 2, c.y + s / 2}, {c.x, c.y - s / 2}};
      cv::fillConvexPoly(img, tri, logo, cv::LINE_AA);
    }
  }
  // Lines of "words": runs of small glyph-sized bars, like text seen from afar.
  const int x_text = c.x + s / 2 + margin;
  const int line_h = std::max(3, static_cast<int>(r.height * rng.uniform(0.08, 0.16)));
  for (int y = r.y + margin; y + line_h <= r.y + r.height - margin; y += line_h * 2) {
    int x = x_text;
    const int x_end = r.x + r.width - margin;
    while (x < x_end) {
      const int word = static_cast<int>(line_h * rng.uniform(1.0, 4.0));
      for (int g = x; g < std::min(x + word, x_end); g += std::max(2, line_h / 2)) {
        const int gh = static_cast<int>(line_h * rng.uniform(0.6, 1.0));
        cv::rectangle(img, cv::Rect(g, y + line_h - gh, std::max(1, line_h / 3), gh),
                      cv::Scalar(pal.ink), cv::FILLED);
      }
      x += word + line_h;
    }
  }
}

cv::Mat makeObjectTexture(const TextureLayout& layout, const Palette& pal, Rng& rng) {
  const int n = kTextureSizePx;
  cv::Mat img(n, n, CV_8UC3, cv::Scalar(pal.base));
  enum class Pattern { kPlain, kStripes, kLabel, kNoise, kStripesAndLabel };
  auto pattern = static_cast<Pattern>(rng.index(5));
  if (pal.neutral && pattern == Pattern::kPlain) pattern = Pattern::kLabel;
  const int side_top = rowOfV(layout.side_v1), side_bottom = rowOfV(layout.side_v0);
  if (pattern == Pattern::kStripes || pattern == Pattern::kStripesAndLabel) {
    // Bands around the object (rows), meridian stripes (columns) or diagonals.
    const int dir = static_cast<int>(rng.index(3));
    const int period = static_cast<int>(rng.uniform(24, 96));
    const double duty = rng.uniform(0.25, 0.6);
    const cv::Vec3b c2 = rng.uniform() < 0.7 ? pal.second : pal.paper;
    for (int y = 0; y < n; ++y) {
      auto* p = img.ptr<cv::Vec3b>(y);
      for (int x = 0; x < n; ++x) {
        const int t = dir == 0 ? y : (dir == 1 ? x : x + y);
        if ((t % period) < duty * period) p[x] = c2;
      }
    }
  }
  if (pattern == Pattern::kNoise) {
    // Mottled two-colour blend, thresholded softly: camouflage/fruit-like patches.
    const cv::Mat field = makeValueNoise(rng, n, n, rng.uniform(24, 80), 3);
    for (int y = 0; y < n; ++y) {
      auto* p = img.ptr<cv::Vec3b>(y);
      const auto* f = field.ptr<float>(y);
      for (int x = 0; x < n; ++x) {
        const double t = std::clamp(0.5 + 2.5 * f[x], 0.0, 1.0);
        for (int c = 0; c < 3; ++c)
          p[x][c] = cv::saturate_cast<uchar>(pal.base[c] * (1 - t) + pal.second[c] * t);
      }
    }
  }
  if ((pattern == Pattern::kLabel || pattern == Pattern::kStripesAndLabel) &&
      side_bottom - side_top > 12) {
    // One to three label patches inside the side band.
    const int labels = 1 + static_cast<int>(rng.index(3));
    const int band = side_bottom - side_top;
    for (int i = 0; i < labels; ++i) {
      const int lh = std::max(8, static_cast<int>(band * rng.uniform(0.3, 0.8)));
      const int lw = static_cast<int>(n * rng.uniform(0.25, 0.9) / labels);
      const int lx =
          static_cast<int>(n * (static_cast<double>(i) / labels) + rng.uniform(0, n / labels - lw));
      const int ly = side_top + static_cast<int>(rng.uniform(0, std::max(1, band - lh)));
      drawLabel(
          img,
          cv::Rect(std::max(0, lx), ly, std::min(lw, n - std::max(0, lx)), std::min(lh, n - ly)),
          pal, rng);
    }
  }
  // Lid, cap or vessel interior.
  if (layout.top != TextureLayout::Top::kNone && layout.top_v0 < 1.0) {
    cv::Vec3b c = pal.base;
    if (layout.top == TextureLayout::Top::kMetal) c = hsvColour(0, 0, rng.uniform(0.6, 0.8));
    if (layout.top == TextureLayout::Top::kInner)
      c = rng.uniform() < 0.6 ? hsvColour(pal.hue, 0.04, 0.93) : pal.second;
    if (layout.top == TextureLayout::Top::kCap)
      c = rng.uniform() < 0.5 ? pal.second : hsvColour(0, 0, rng.uniform() < 0.5 ? 0.95 : 0.12);
    cv::rectangle(img, cv::Rect(0, 0, n, rowOfV(layout.top_v0)), cv::Scalar(c), cv::FILLED);
  }
  // The plain strip for handles.
  const int strip_top = rowOfV(kPlainStripV);
  cv::rectangle(img, cv::Rect(0, strip_top, n, n - strip_top), cv::Scalar(pal.base), cv::FILLED);
  // Fine print/material texture, ±2.5 %, so that stereo finds something even on plain parts.
  const cv::Mat grain = makeValueNoise(rng, n, n, 2.0, 2);
  for (int y = 0; y < n; ++y) {
    auto* p = img.ptr<cv::Vec3b>(y);
    const auto* g = grain.ptr<float>(y);
    for (int x = 0; x < n; ++x) {
      for (int c = 0; c < 3; ++c)
        p[x][c] = cv::saturate_cast<uchar>(p[x][c] * (1.0 + 0.025 * g[x]));
    }
  }
  return img;
}

// =============================================================================================
// Writing

std::uint64_t mix64(std::uint64_t x) {  // splitmix64 finaliser: decorrelates nearby seeds
  x += 0x9E3779B97F4A7C15ULL;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
  return x ^ (x >> 31);
}

Kind kindOf(std::uint64_t seed, int index) {
  // Each block of six objects is a permutation of all kinds, drawn from (seed, block).
  Rng rng(mix64(seed ^ mix64(0xB10C0000ULL + static_cast<std::uint64_t>(index / 6))));
  std::array<Kind, 6> order = kAllKinds;
  for (std::size_t i = order.size() - 1; i > 0; --i) std::swap(order[i], order[rng.index(i + 1)]);
  return order[static_cast<std::size_t>(index % 6)];
}

/// x rounded to `decimals` decimals, as the nearest double to that decimal (an exact integer
/// divided by an exact power of ten), so that a shortest-form writer prints it with at most
/// that many decimals.
double quantize(double x, int decimals) {
  const double scale = std::pow(10.0, decimals);
  return std::round(x * scale) / scale + 0.0;
}

/// Vertex normals as area-weighted means of the face normals; quantised like the positions.
void computeNormals(TriangleMesh& mesh) {
  mesh.normals.assign(mesh.vertices.size(), Vector3d::Zero());
  for (const auto& f : mesh.faces) {
    const Vector3d n = (mesh.vertices[f[1]] - mesh.vertices[f[0]])
                           .cross(mesh.vertices[f[2]] - mesh.vertices[f[0]]);
    for (int k = 0; k < 3; ++k) mesh.normals[f[k]] += n;
  }
  for (auto& n : mesh.normals) {
    n.normalize();
    for (int k = 0; k < 3; ++k) n[k] = quantize(n[k], 6);
  }
}

void writeObjectFolder(const fs::path& folder, const std::string& id, std::uint64_t seed,
                       ObjectModel& model, const Palette& pal, Rng& rng) {
  // Visual: positions and uvs quantised to 1 µm / 1e-6 so the OBJ's 6-decimal text is exact,
  // which keeps bbox_* equal to the AABB of the vertices as read back.
  TriangleMesh& vis = model.visual;
  for (auto& p : vis.vertices) {
    for (int k = 0; k < 3; ++k) p[k] = quantize(p[k], 6);
  }
  for (auto& t : vis.uvs) {
    for (int k = 0; k < 2; ++k) t[k] = quantize(t[k], 6);
  }
  computeNormals(vis);
  NUDGE_CHECK(isClosed(vis) && signedVolume(vis) > 0, id,
              ": visual mesh is not closed and "
              "outward (internal error)");
  writeObj(folder / "visual.obj", vis);
  writePng(folder / "texture.png", makeObjectTexture(model.layout, pal, rng));

  NUDGE_CHECK(!model.collision_points.empty() &&
                  static_cast<int>(model.collision_points.size()) <= kMaxCollisionPieces,
              id, ": ", model.collision_points.size(), " collision pieces (internal error)");
  nlohmann::ordered_json files = nlohmann::ordered_json::array();
  for (std::size_t i = 0; i < model.collision_points.size(); ++i) {
    char name[48];
    std::snprintf(name, sizeof(name), "collision_%02zu.stl", i);
    writeBinaryStl(folder / name, convexHull(model.collision_points[i]));
    files.push_back(name);
  }

  Vector3d lo = vis.vertices.front(), hi = lo;
  for (const auto& p : vis.vertices) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const double mass =
      quantize(std::clamp(model.density_kg_m3 * signedVolume(vis), kMinMassKg, kMaxMassKg), 3);
  nlohmann::ordered_json j;
  j["id"] = id;
  j["name"] = std::string(colourName(pal)) + " " + kindName(model.kind);
  j["mass_kg"] = mass;
  j["bbox_min"] = {lo.x(), lo.y(), lo.z()};
  j["bbox_max"] = {hi.x(), hi.y(), hi.z()};
  j["visual"] = "visual.obj";
  j["texture"] = "texture.png";
  j["collision"] = files;
  j["source"] = "nudge procedural object set (seed " + std::to_string(seed) + ")";
  j["license"] = "CC0";
  std::ofstream out(folder / "object.json", std::ios::binary);
  out << j.dump(2) << '\n';
  out.flush();
  NUDGE_CHECK(out.good(), (folder / "object.json").string(), ": write failed");
}

}  // namespace

std::vector<std::string> writeProceduralObjectSet(std::uint64_t seed, int count,
                                                  const fs::path& dir) {
  NUDGE_CHECK(count >= 1 && count <= kMaxCount, "writeProceduralObjectSet: count = ", count,
              " must lie in [1, ", kMaxCount, "]");
  ensureWritableDir(dir);
  std::vector<std::string> ids;
  for (int i = 0; i < count; ++i) {
    const Kind kind = kindOf(seed, i);
    char id[48];
    std::snprintf(id, sizeof(id), "p%02d_%s", i, kindName(kind));
    // Object i's stream depends only on (seed, i).
    Rng rng(mix64(seed ^ mix64(static_cast<std::uint64_t>(i) + 1)));
    Rng shape_rng = rng.split(), colour_rng = rng.split();
    ObjectModel model = makeModel(kind, shape_rng);
    const Palette pal = drawPalette(colour_rng);

    const fs::path final_dir = dir / id;
    const fs::path tmp = dir / (std::string(".tmp-") + id + "-" + std::to_string(::getpid()));
    std::error_code ec;
    fs::remove_all(tmp, ec);
    try {
      fs::create_directory(tmp);
      writeObjectFolder(tmp, id, seed, model, pal, colour_rng);
      fs::remove_all(final_dir, ec);
      NUDGE_CHECK(!ec, final_dir.string(), ": cannot replace the existing folder (", ec.message(),
                  ")");
      fs::rename(tmp, final_dir, ec);
      NUDGE_CHECK(!ec, final_dir.string(), ": cannot move the new object folder into place (",
                  ec.message(), ")");
    } catch (const fs::filesystem_error& e) {
      fs::remove_all(tmp, ec);
      NUDGE_FAIL(tmp.string(), ": ", e.what());
    } catch (...) {
      fs::remove_all(tmp, ec);
      throw;
    }
    ids.emplace_back(id);
  }
  return ids;
}

}  // namespace nudge::sim
