#include "nudge/grasp/grasp_planner.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <sstream>
#include <unordered_map>
#include <unordered_set>

#include "nudge/core/check.hpp"
#include "nudge/geometry/kdtree.hpp"
#include "nudge/geometry/normals.hpp"

namespace nudge::grasp {
namespace {

constexpr double kDegToRad = M_PI / 180.0;
constexpr double kInf = std::numeric_limits<double>::infinity();
/// The planner's collision tests use float coordinates in each orientation's frame; points are
/// counted as colliding this much earlier than the margin, so that every candidate it returns also
/// passes gripperCollides / gripperSweepCollides (double precision, in G) with the same margin.
constexpr double kMarginSlack_m = 1e-4;

// ---- Gripper parts in G
// ---------------------------------------------------------------------------

/// The gripper's parts in G at one opening, swept back along -z_G by `sweep`: five axis-aligned
/// boxes (thumb pad, finger pad, thumb link, finger link, palm) and the forearm cylinder on the
/// z_G axis.
struct Parts {
  std::array<Eigen::Vector3d, 5> lo, hi;
  double cyl_radius = 0, cyl_zlo = 0, cyl_zhi = 0;
};

Parts gripperParts(const GripperModel& g, double width, double sweep) {
  Parts p;
  const auto box = [&](int i, const Eigen::Vector3d& c, const Eigen::Vector3d& h) {
    p.lo[i] = c - h;
    p.hi[i] = c + h;
    p.lo[i].z() -= sweep;
  };
  const double w2 = 0.5 * width;
  box(0, {0.0, -(w2 + g.pad_half_m.y()), g.pad_center_z_m}, g.pad_half_m);
  box(1, {0.0, w2 + g.pad_half_m.y(), g.pad_center_z_m}, g.pad_half_m);
  box(2, {0.0, -(w2 + g.finger_half_m.y()), g.finger_center_z_m}, g.finger_half_m);
  box(3, {0.0, w2 + g.finger_half_m.y(), g.finger_center_z_m}, g.finger_half_m);
  box(4, {0.0, 0.0, g.palm_center_z_m}, g.palm_half_m);
  p.cyl_radius = g.forearm_radius_m;
  p.cyl_zhi = g.palmBackZ();
  p.cyl_zlo = g.palmBackZ() - g.forearm_length_m - sweep;
  return p;
}

double boxDistance(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, const Eigen::Vector3d& q) {
  const Eigen::Vector3d d = (lo - q).cwiseMax(q - hi).cwiseMax(0.0);
  return d.norm();
}

double cylinderDistance(const Parts& p, const Eigen::Vector3d& q) {
  const double dr = std::max(0.0, std::sqrt(q.x() * q.x() + q.y() * q.y()) - p.cyl_radius);
  const double dz = std::max({0.0, p.cyl_zlo - q.z(), q.z() - p.cyl_zhi});
  return std::sqrt(dr * dr + dz * dz);
}

/// Euclidean distance of q (in G) to the nearest part.
double partsDistance(const Parts& p, const Eigen::Vector3d& q) {
  double d = cylinderDistance(p, q);
  for (int i = 0; i < 5; ++i) d = std::min(d, boxDistance(p.lo[i], p.hi[i], q));
  return d;
}

double partsPlaneDistance(const Parts& p, const Eigen::Isometry3d& X_WG, const Plane& plane) {
  const Eigen::Matrix3d& R = X_WG.linear();
  const Eigen::Vector3d n_G = R.transpose() * plane.normal;
  double best = kInf;
  for (int i = 0; i < 5; ++i) {
    const Eigen::Vector3d c = 0.5 * (p.lo[i] + p.hi[i]);
    const Eigen::Vector3d h = 0.5 * (p.hi[i] - p.lo[i]);
    best = std::min(best, plane.signedDistance(X_WG * c) - n_G.cwiseAbs().dot(h));
  }
  const double radial = p.cyl_radius * std::sqrt(std::max(0.0, 1.0 - n_G.z() * n_G.z()));
  for (const double z : {p.cyl_zlo, p.cyl_zhi})
    best = std::min(best, plane.signedDistance(X_WG * Eigen::Vector3d(0.0, 0.0, z)) - radial);
  return best;
}

// ---- Column grid
// ----------------------------------------------------------------------------------

/// Points binned on a 2-D grid of (u, v) cells, each cell's points sorted by w: a box query visits
/// only the cells under the box and, by binary search, the points within its w range. Rebuilt per
/// orientation with its buffers kept (STYLE.md §9).
class ColumnGrid {
 public:
  /// Bins `uvw` (the id of point i is i). Without `sort_w` the cells are not sorted by w, and
  /// queries must then span all w (the slabs, which take every y).
  void build(const std::vector<Eigen::Vector3f>& uvw, float cell, bool sort_w = true) {
    cell_ = cell;
    const std::size_t n = uvw.size();
    points_.resize(n);
    ids_.resize(n);
    if (n == 0) {
      nu_ = nv_ = 0;
      start_.assign(1, 0);
      return;
    }
    Eigen::Vector3f lo = uvw[0], hi = uvw[0];
    for (const auto& p : uvw) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
    u0_ = lo.x();
    v0_ = lo.y();
    nu_ = static_cast<int>((hi.x() - lo.x()) / cell) + 1;
    nv_ = static_cast<int>((hi.y() - lo.y()) / cell) + 1;
    start_.assign(static_cast<std::size_t>(nu_) * nv_ + 1, 0);
    cell_of_.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      const int cu = std::min(nu_ - 1, static_cast<int>((uvw[i].x() - u0_) / cell));
      const int cv = std::min(nv_ - 1, static_cast<int>((uvw[i].y() - v0_) / cell));
      cell_of_[i] = cv * nu_ + cu;
      ++start_[static_cast<std::size_t>(cell_of_[i]) + 1];
    }
    for (std::size_t c = 1; c < start_.size(); ++c) start_[c] += start_[c - 1];
    fill_.assign(start_.begin(), start_.end() - 1);
    for (std::size_t i = 0; i < n; ++i) {
      const int slot = fill_[static_cast<std::size_t>(cell_of_[i])]++;
      points_[static_cast<std::size_t>(slot)] = uvw[i];
      ids_[static_cast<std::size_t>(slot)] = static_cast<int>(i);
    }
    order_.clear();
    for (std::size_t c = 0; sort_w && c + 1 < start_.size(); ++c) {
      const int b = start_[c], e = start_[c + 1];
      if (e - b < 2) continue;
      order_.resize(static_cast<std::size_t>(e - b));
      for (int k = 0; k < e - b; ++k) order_[static_cast<std::size_t>(k)] = b + k;
      std::sort(order_.begin(), order_.end(), [&](int a, int bb) {
        return points_[static_cast<std::size_t>(a)].z() < points_[static_cast<std::size_t>(bb)].z();
      });
      tmp_points_.clear();
      tmp_ids_.clear();
      for (const int k : order_) {
        tmp_points_.push_back(points_[static_cast<std::size_t>(k)]);
        tmp_ids_.push_back(ids_[static_cast<std::size_t>(k)]);
      }
      std::copy(tmp_points_.begin(), tmp_points_.end(), points_.begin() + b);
      std::copy(tmp_ids_.begin(), tmp_ids_.end(), ids_.begin() + b);
    }
  }

  /// Calls f(uvw, id) for every point with u in [ulo, uhi], v in [vlo, vhi], w in [wlo, whi];
  /// stops early when f returns false. Returns false if stopped.
  template <typename F>
  bool query(float ulo, float uhi, float vlo, float vhi, float wlo, float whi, F&& f) const {
    if (nu_ == 0) return true;
    const int cu0 = std::max(0, static_cast<int>(std::floor((ulo - u0_) / cell_)));
    const int cu1 = std::min(nu_ - 1, static_cast<int>(std::floor((uhi - u0_) / cell_)));
    const int cv0 = std::max(0, static_cast<int>(std::floor((vlo - v0_) / cell_)));
    const int cv1 = std::min(nv_ - 1, static_cast<int>(std::floor((vhi - v0_) / cell_)));
    for (int cv = cv0; cv <= cv1; ++cv)
      for (int cu = cu0; cu <= cu1; ++cu) {
        const std::size_t c = static_cast<std::size_t>(cv) * nu_ + cu;
        const auto b = points_.begin() + start_[c], e = points_.begin() + start_[c + 1];
        auto it = std::lower_bound(b, e, wlo,
                                   [](const Eigen::Vector3f& p, float w) { return p.z() < w; });
        for (; it != e && it->z() <= whi; ++it) {
          if (it->x() < ulo || it->x() > uhi || it->y() < vlo || it->y() > vhi) continue;
          if (!f(*it, ids_[static_cast<std::size_t>(it - points_.begin())])) return false;
        }
      }
    return true;
  }

 private:
  float cell_ = 0.01f, u0_ = 0, v0_ = 0;
  int nu_ = 0, nv_ = 0;
  std::vector<int> start_, fill_, cell_of_, ids_, order_, tmp_ids_;
  std::vector<Eigen::Vector3f> points_, tmp_points_;
};

// ---- Input preparation
// ----------------------------------------------------------------------------

/// One point per voxel of size `voxel` (the first in input order); voxel 0 keeps all.
std::vector<int> thinIndices(const std::vector<Eigen::Vector3f>& points, double voxel) {
  std::vector<int> keep;
  keep.reserve(points.size());
  if (voxel <= 0.0) {
    for (std::size_t i = 0; i < points.size(); ++i) keep.push_back(static_cast<int>(i));
    return keep;
  }
  std::unordered_set<std::uint64_t> seen;
  seen.reserve(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d p = points[i].cast<double>() / voxel;
    // 21 bits per axis: +-1e6 voxels, i.e. +-3 km at 3 mm.
    const auto key = [](double x) {
      return static_cast<std::uint64_t>(static_cast<std::int64_t>(std::floor(x)) + (1 << 20)) &
             0x1FFFFFu;
    };
    const std::uint64_t k = key(p.x()) | (key(p.y()) << 21) | (key(p.z()) << 42);
    if (seen.insert(k).second) keep.push_back(static_cast<int>(i));
  }
  return keep;
}

/// The major axis of the points projected on the plane spanned by b1, b2 (2-D PCA in closed
/// form), as a unit vector in that plane.
Eigen::Vector3d majorAxis(const std::vector<Eigen::Vector3f>& points, const Eigen::Vector3d& c,
                          const Eigen::Vector3d& b1, const Eigen::Vector3d& b2) {
  double sxx = 0, syy = 0, sxy = 0;
  for (const auto& pf : points) {
    const Eigen::Vector3d p = pf.cast<double>() - c;
    const double x = p.dot(b1), y = p.dot(b2);
    sxx += x * x;
    syy += y * y;
    sxy += x * y;
  }
  const double angle = 0.5 * std::atan2(2.0 * sxy, sxx - syy);
  return std::cos(angle) * b1 + std::sin(angle) * b2;
}

constexpr double kGravity = 9.81;  // [m/s^2]

/// A unit vector orthogonal to unit v.
Eigen::Vector3d anyOrthogonal(const Eigen::Vector3d& v) {
  const Eigen::Vector3d t =
      std::abs(v.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  return (t - t.dot(v) * v).normalized();
}

std::string checkCloud(const PointCloud& cloud, const char* name) {
  const std::string v = cloud.validate();
  if (!v.empty()) return std::string(name) + ": " + v;
  for (std::size_t i = 0; i < cloud.size(); ++i)
    if (!cloud.points_W[i].allFinite()) {
      std::ostringstream os;
      os << name << " point " << i << " is not finite";
      return os.str();
    }
  if (cloud.hasNormals())
    for (std::size_t i = 0; i < cloud.size(); ++i)
      if (!cloud.normals_W[i].allFinite()) {
        std::ostringstream os;
        os << name << " normal " << i << " is not finite";
        return os.str();
      }
  return {};
}

/// One accepted grasp before the final selection.
struct Accepted {
  GraspCandidate c;
  Eigen::Vector3d g_W;  ///< grasp centre
};

}  // namespace

// ---- Validation
// -----------------------------------------------------------------------------------

MassEstimate estimateMass(const std::vector<Eigen::Vector3f>& points_W, const Eigen::Vector3d& origin_W,
                          const Eigen::Vector3d& e1, const Eigen::Vector3d& e2,
                          const Eigen::Vector3d& up, double cell_m) {
  NUDGE_CHECK(std::isfinite(cell_m) && cell_m > 0.0, "estimateMass: cell_m = ", cell_m,
              " must be finite and > 0");
  struct Column {
    double lo = kInf, hi = -kInf;
  };
  std::unordered_map<std::int64_t, Column> columns;
  std::vector<Eigen::Vector2d> footprint;
  footprint.reserve(points_W.size());
  for (const auto& pf : points_W) {
    const Eigen::Vector3d p = pf.cast<double>() - origin_W;
    const Eigen::Vector2d q(p.dot(e1), p.dot(e2));
    footprint.push_back(q);
    const auto i = static_cast<std::int64_t>(std::floor(q.x() / cell_m));
    const auto j = static_cast<std::int64_t>(std::floor(q.y() / cell_m));
    Column& c = columns[(i << 32) ^ (j & 0xffffffff)];
    c.lo = std::min(c.lo, p.dot(up));
    c.hi = std::max(c.hi, p.dot(up));
  }
  MassEstimate m;
  if (columns.empty()) {
    m.centroid_W = origin_W;
    return m;
  }
  // The convex hull of the footprint (Andrew's monotone chain).
  std::sort(footprint.begin(), footprint.end(), [](const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    return a.x() < b.x() || (a.x() == b.x() && a.y() < b.y());
  });
  const auto cross = [](const Eigen::Vector2d& o, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    return (a.x() - o.x()) * (b.y() - o.y()) - (a.y() - o.y()) * (b.x() - o.x());
  };
  std::vector<Eigen::Vector2d> hull(2 * footprint.size());
  std::size_t k = 0;
  for (std::size_t i = 0; i < footprint.size(); ++i) {
    while (k >= 2 && cross(hull[k - 2], hull[k - 1], footprint[i]) <= 0) --k;
    hull[k++] = footprint[i];
  }
  for (std::size_t i = footprint.size() - 1, t = k + 1; i-- > 0;) {
    while (k >= t && cross(hull[k - 2], hull[k - 1], footprint[i]) <= 0) --k;
    hull[k++] = footprint[i];
  }
  hull.resize(k > 0 ? k - 1 : 0);  // counter-clockwise, the first point not repeated
  const auto inside = [&](const Eigen::Vector2d& q) {
    if (hull.size() < 3) return false;
    for (std::size_t i = 0; i < hull.size(); ++i)
      if (cross(hull[i], hull[(i + 1) % hull.size()], q) < 0) return false;
    return true;
  };
  // The columns whose centre lies inside the hull, each its span times the cell's area: free of
  // the grid's phase (a face on a cell border adds a column outside the hull, not a full one).
  Eigen::Vector3d moment = Eigen::Vector3d::Zero();
  for (const auto& [key, c] : columns) {
    const auto i = key >> 32;
    const auto j = static_cast<std::int64_t>(static_cast<std::int32_t>(key & 0xffffffff));
    const Eigen::Vector2d q((static_cast<double>(i) + 0.5) * cell_m, (static_cast<double>(j) + 0.5) * cell_m);
    if (!inside(q)) continue;
    const double v = cell_m * cell_m * (c.hi - c.lo);
    m.volume_m3 += v;
    moment += v * (q.x() * e1 + q.y() * e2 + 0.5 * (c.lo + c.hi) * up);
  }
  m.centroid_W = origin_W + (m.volume_m3 > 0.0 ? Eigen::Vector3d(moment / m.volume_m3)
                                               : Eigen::Vector3d::Zero());
  return m;
}

std::string GripperModel::validate() const {
  std::ostringstream os;
  const auto positive = [&](const char* name, double v) {
    if (os.tellp() == 0 && !(std::isfinite(v) && v > 0.0))
      os << "GripperModel." << name << " = " << v << ": must be finite and > 0";
  };
  const auto finite = [&](const char* name, double v) {
    if (os.tellp() == 0 && !std::isfinite(v))
      os << "GripperModel." << name << " = " << v << ": must be finite";
  };
  positive("max_width_m", max_width_m);
  for (int i = 0; i < 3; ++i) {
    positive("pad_half_m[i]", pad_half_m[i]);
    positive("finger_half_m[i]", finger_half_m[i]);
    positive("palm_half_m[i]", palm_half_m[i]);
  }
  finite("pad_center_z_m", pad_center_z_m);
  finite("finger_center_z_m", finger_center_z_m);
  finite("palm_center_z_m", palm_center_z_m);
  positive("forearm_radius_m", forearm_radius_m);
  positive("grip_force_n", grip_force_n);
  positive("pad_friction", pad_friction);
  if (os.tellp() == 0 && !(std::isfinite(pad_torsional_friction_m) && pad_torsional_friction_m >= 0.0))
    os << "GripperModel.pad_torsional_friction_m = " << pad_torsional_friction_m
       << ": must be finite and >= 0";
  if (os.tellp() == 0 && !(std::isfinite(forearm_length_m) && forearm_length_m >= 0.0))
    os << "GripperModel.forearm_length_m = " << forearm_length_m << ": must be finite and >= 0";
  return os.str();
}

std::string GraspPlannerConfig::validate() const {
  std::ostringstream os;
  const auto check = [&](bool ok, const char* name, double v, const char* constraint) {
    if (os.tellp() == 0 && !ok)
      os << "GraspPlannerConfig." << name << " = " << v << ": " << constraint;
  };
  const auto fin = [](double v) { return std::isfinite(v); };
  check(fin(friction_coefficient) && friction_coefficient > 0, "friction_coefficient",
        friction_coefficient, "must be finite and > 0");
  check(fin(assumed_density_kg_m3) && assumed_density_kg_m3 >= 0, "assumed_density_kg_m3",
        assumed_density_kg_m3, "must be finite and >= 0");
  check(fin(mass_cell_m) && mass_cell_m > 0, "mass_cell_m", mass_cell_m, "must be finite and > 0");
  check(num_tilts >= 1, "num_tilts", num_tilts, "must be >= 1");
  check(fin(max_tilt_deg) && max_tilt_deg >= 0 && max_tilt_deg <= 90, "max_tilt_deg", max_tilt_deg,
        "must be in [0, 90]");
  check(num_azimuths >= 1, "num_azimuths", num_azimuths, "must be >= 1");
  check(num_closing_angles >= 1, "num_closing_angles", num_closing_angles, "must be >= 1");
  check(fin(position_step_m) && position_step_m > 0, "position_step_m", position_step_m,
        "must be finite and > 0");
  check(fin(clearance_m) && clearance_m >= 0, "clearance_m", clearance_m,
        "must be finite and >= 0");
  check(fin(pregrasp_distance_m) && pregrasp_distance_m >= 0, "pregrasp_distance_m",
        pregrasp_distance_m, "must be finite and >= 0");
  check(fin(collision_margin_m) && collision_margin_m >= 0, "collision_margin_m",
        collision_margin_m, "must be finite and >= 0");
  check(fin(object_margin_m) && object_margin_m >= 0, "object_margin_m", object_margin_m,
        "must be finite and >= 0");
  check(fin(contact_band_m) && contact_band_m > 0, "contact_band_m", contact_band_m,
        "must be finite and > 0");
  check(fin(min_clearance_m) && min_clearance_m <= clearance_m, "min_clearance_m", min_clearance_m,
        "must be finite and at most clearance_m");
  check(min_clearance_m > object_margin_m + kMarginSlack_m, "min_clearance_m", min_clearance_m,
        "must exceed object_margin_m (the pads would touch the contacts at the open width)");
  check(fin(min_pad_inset_m) && min_pad_inset_m >= 0, "min_pad_inset_m", min_pad_inset_m,
        "must be finite and >= 0");
  check(min_slab_points >= 2, "min_slab_points", min_slab_points, "must be >= 2");
  check(fin(min_patch_share_in_cone) && min_patch_share_in_cone >= 0 && min_patch_share_in_cone <= 1,
        "min_patch_share_in_cone", min_patch_share_in_cone, "must be in [0, 1]");
  check(fin(weight_antipodal) && weight_antipodal >= 0, "weight_antipodal", weight_antipodal,
        "must be finite and >= 0");
  check(fin(weight_centring) && weight_centring >= 0, "weight_centring", weight_centring,
        "must be finite and >= 0");
  check(fin(weight_clearance) && weight_clearance >= 0, "weight_clearance", weight_clearance,
        "must be finite and >= 0");
  check(fin(weight_top_down) && weight_top_down >= 0, "weight_top_down", weight_top_down,
        "must be finite and >= 0");
  check(weight_antipodal + weight_centring + weight_clearance + weight_top_down > 0,
        "weight_antipodal", weight_antipodal, "the four weights must not sum to 0");
  check(fin(centring_scale_m) && centring_scale_m > 0, "centring_scale_m", centring_scale_m,
        "must be finite and > 0");
  check(fin(clearance_scale_m) && clearance_scale_m > 0, "clearance_scale_m", clearance_scale_m,
        "must be finite and > 0");
  check(max_candidates >= 1, "max_candidates", max_candidates, "must be >= 1");
  check(fin(duplicate_distance_m) && duplicate_distance_m >= 0, "duplicate_distance_m",
        duplicate_distance_m, "must be finite and >= 0");
  check(fin(duplicate_angle_deg) && duplicate_angle_deg >= 0 && duplicate_angle_deg <= 180,
        "duplicate_angle_deg", duplicate_angle_deg, "must be in [0, 180]");
  check(fin(max_azimuth_from_robot_deg) && max_azimuth_from_robot_deg >= 0 &&
            max_azimuth_from_robot_deg <= 180,
        "max_azimuth_from_robot_deg", max_azimuth_from_robot_deg, "must be in [0, 180]");
  check(fin(object_below_support_m) && object_below_support_m >= 0, "object_below_support_m",
        object_below_support_m, "must be finite and >= 0");
  check(fin(object_voxel_m) && object_voxel_m >= 0, "object_voxel_m", object_voxel_m,
        "must be finite and >= 0");
  check(fin(scene_voxel_m) && scene_voxel_m >= 0, "scene_voxel_m", scene_voxel_m,
        "must be finite and >= 0");
  check(normal_k >= 3, "normal_k", normal_k, "must be >= 3");
  check(min_object_points >= 1, "min_object_points", min_object_points, "must be >= 1");
  return os.str();
}

const char* toString(GraspPlanStatus status) {
  switch (status) {
    case GraspPlanStatus::kPlanned:
      return "planned";
    case GraspPlanStatus::kNoCandidate:
      return "no candidate";
    case GraspPlanStatus::kBadInput:
      return "bad input";
  }
  return "unknown";
}

const GraspCandidate& GraspPlan::best() const {
  NUDGE_CHECK(!candidates.empty(), "GraspPlan::best: no candidate (", toString(status), ": ",
              message, ")");
  return candidates.front();
}

// ---- Public collision tests
// -----------------------------------------------------------------------

bool gripperSweepCollides(const GripperModel& gripper, const Eigen::Isometry3d& X_WG,
                          double width_m, double sweep_m,
                          const std::vector<Eigen::Vector3f>& points_W, double margin_m,
                          int* num_hits) {
  const std::string v = gripper.validate();
  NUDGE_CHECK(v.empty(), "gripperSweepCollides: ", v);
  NUDGE_CHECK(std::isfinite(width_m) && width_m >= 0, "gripperSweepCollides: width_m = ", width_m,
              " must be finite and >= 0");
  NUDGE_CHECK(std::isfinite(sweep_m) && sweep_m >= 0, "gripperSweepCollides: sweep_m = ", sweep_m,
              " must be finite and >= 0");
  NUDGE_CHECK(std::isfinite(margin_m) && margin_m >= 0,
              "gripperSweepCollides: margin_m = ", margin_m, " must be finite and >= 0");
  const Parts parts = gripperParts(gripper, width_m, sweep_m);
  const Eigen::Isometry3d X_GW = X_WG.inverse();
  int hits = 0;
  for (const auto& p : points_W) {
    if (partsDistance(parts, X_GW * p.cast<double>()) > margin_m) continue;
    ++hits;
    if (num_hits == nullptr) break;
  }
  if (num_hits != nullptr) *num_hits = hits;
  return hits > 0;
}

bool gripperCollides(const GripperModel& gripper, const Eigen::Isometry3d& X_WG, double width_m,
                     const std::vector<Eigen::Vector3f>& points_W, double margin_m, int* num_hits) {
  return gripperSweepCollides(gripper, X_WG, width_m, 0.0, points_W, margin_m, num_hits);
}

double gripperPlaneDistance(const GripperModel& gripper, const Eigen::Isometry3d& X_WG,
                            double width_m, double sweep_m, const Plane& plane) {
  return partsPlaneDistance(gripperParts(gripper, width_m, sweep_m), X_WG, plane);
}

// ---- Planner
// --------------------------------------------------------------------------------------

GraspPlan planGrasps(const GraspInput& input, const GripperModel& gripper,
                     const GraspPlannerConfig& config) {
  const auto t0 = std::chrono::steady_clock::now();
  {
    const std::string g = gripper.validate();
    NUDGE_CHECK(g.empty(), "planGrasps: ", g);
    const std::string c = config.validate();
    NUDGE_CHECK(c.empty(), "planGrasps: ", c);
  }
  GraspPlan plan;
  const auto finish = [&](GraspPlanStatus status, std::string message) {
    plan.status = status;
    plan.message = std::move(message);
    plan.ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return plan;
  };

  // ---- 1. Input checks and preparation.
  if (input.object_W.empty()) return finish(GraspPlanStatus::kBadInput, "object_W is empty");
  if (std::string e = checkCloud(input.object_W, "object_W"); !e.empty())
    return finish(GraspPlanStatus::kBadInput, e);
  if (std::string e = checkCloud(input.scene_W, "scene_W"); !e.empty())
    return finish(GraspPlanStatus::kBadInput, e);
  if (!input.robot_W.allFinite())
    return finish(GraspPlanStatus::kBadInput, "robot_W is not finite");
  if (input.support_W) {
    const Plane& s = *input.support_W;
    if (!s.normal.allFinite() || !std::isfinite(s.d) || std::abs(s.normal.norm() - 1.0) > 1e-3) {
      std::ostringstream os;
      os << "support_W must have a finite unit normal and offset (|n| = " << s.normal.norm()
         << ", d = " << s.d << ")";
      return finish(GraspPlanStatus::kBadInput, os.str());
    }
    if (s.normal.z() <= 0.0)
      return finish(GraspPlanStatus::kBadInput,
                    "support_W normal must point up (+z_W component > 0; gravity is -z_W)");
  }
  const Eigen::Vector3d up =
      input.support_W ? input.support_W->normal.normalized() : Eigen::Vector3d::UnitZ();

  std::vector<Eigen::Vector3f> obj;
  std::vector<Eigen::Vector3f> obj_n;
  {
    std::vector<int> keep = thinIndices(input.object_W.points_W, config.object_voxel_m);
    if (input.support_W && config.drop_object_below_support) {
      // GraspPlannerConfig::drop_object_below_support: nothing of the object reaches through its
      // support.
      const std::size_t before = keep.size();
      keep.erase(std::remove_if(keep.begin(), keep.end(),
                                [&](int i) {
                                  const Eigen::Vector3d p =
                                      input.object_W.points_W[static_cast<std::size_t>(i)].cast<double>();
                                  return input.support_W->signedDistance(p) < -config.object_below_support_m;
                                }),
                 keep.end());
      plan.num_object_below_support = static_cast<int>(before - keep.size());
    }
    obj.reserve(keep.size());
    for (const int i : keep) obj.push_back(input.object_W.points_W[static_cast<std::size_t>(i)]);
    if (static_cast<int>(obj.size()) < config.min_object_points) {
      std::ostringstream os;
      os << "object_W has " << obj.size() << " points after thinning, fewer than min_object_points "
         << config.min_object_points;
      return finish(GraspPlanStatus::kBadInput, os.str());
    }
    if (input.object_W.hasNormals()) {
      for (const int i : keep)
        obj_n.push_back(input.object_W.normals_W[static_cast<std::size_t>(i)]);
    } else {
      KnnNormalConfig nc;
      nc.k = config.normal_k;
      nc.num_threads = 1;
      obj_n = estimateKnnNormals(PointCloud::fromPoints(obj), nc).normals_W;
    }
    for (auto& n : obj_n) {
      const float len = n.norm();
      n = len > 0.5f ? Eigen::Vector3f(n / len) : Eigen::Vector3f::Zero();
    }
  }
  plan.num_object_points = static_cast<int>(obj.size());

  // ---- 2. Object frame: up, horizontal principal axes, bounding-box centre.
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& p : obj) centroid += p.cast<double>();
  centroid /= static_cast<double>(obj.size());
  const Eigen::Vector3d h0 = anyOrthogonal(up);
  const Eigen::Vector3d e1 = majorAxis(obj, centroid, h0, up.cross(h0));
  const Eigen::Vector3d e2 = up.cross(e1);
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(kInf), hi = -lo;
  for (const auto& pf : obj) {
    const Eigen::Vector3d p = pf.cast<double>() - centroid;
    const Eigen::Vector3d q(p.dot(e1), p.dot(e2), p.dot(up));
    lo = lo.cwiseMin(q);
    hi = hi.cwiseMax(q);
  }
  const Eigen::Vector3d mid = 0.5 * (lo + hi);
  const Eigen::Vector3d center = centroid + mid.x() * e1 + mid.y() * e2 + mid.z() * up;
  double object_radius = 0.0;
  for (const auto& p : obj)
    object_radius = std::max(object_radius, (p.cast<double>() - center).norm());

  // The hold rule's mass and centre of mass (GraspPlannerConfig::assumed_density_kg_m3).
  const bool hold_rule = config.assumed_density_kg_m3 > 0.0;
  double weight_n = 0.0;
  Eigen::Vector3d com = center;
  if (hold_rule) {
    const MassEstimate m = estimateMass(obj, centroid, e1, e2, up, config.mass_cell_m);
    plan.estimated_mass_kg = config.assumed_density_kg_m3 * m.volume_m3;
    plan.estimated_com_W = com = m.centroid_W;
    weight_n = kGravity * plan.estimated_mass_kg;
  }
  const double max_weight_n = 2.0 * gripper.pad_friction * gripper.grip_force_n;
  const double max_torque_nm = 2.0 * gripper.pad_torsional_friction_m * gripper.grip_force_n;

  // Scene: drop points on/below the support, on the object, beyond reach; thin.
  std::vector<Eigen::Vector3f> scene;
  {
    const KdTree3f object_tree(obj);
    const float overlap = static_cast<float>(2.0 * config.object_voxel_m);
    const double reach = object_radius + config.pregrasp_distance_m - gripper.palmBackZ() +
                         gripper.forearm_length_m +
                         std::max(gripper.palm_half_m.maxCoeff(), gripper.forearm_radius_m) +
                         config.clearance_scale_m + config.collision_margin_m + gripper.max_width_m;
    std::vector<Eigen::Vector3f> kept;
    for (const auto& p : input.scene_W.points_W) {
      const Eigen::Vector3d pd = p.cast<double>();
      if ((pd - center).norm() > reach) continue;
      if (input.support_W && input.support_W->signedDistance(pd) <= config.collision_margin_m)
        continue;
      if (overlap > 0 && object_tree.nearest(p).sq_dist <= overlap * overlap) continue;
      kept.push_back(p);
    }
    for (const int i : thinIndices(kept, config.scene_voxel_m))
      scene.push_back(kept[static_cast<std::size_t>(i)]);
  }
  plan.num_scene_points = static_cast<int>(scene.size());

  // ---- 3. Approach directions and closing axes.
  struct Orientation {
    Eigen::Matrix3d R;  ///< columns x_G, y_G, z_G in W
    double tilt_deg;
    bool reachable;
  };
  std::vector<Orientation> orientations;
  {
    std::vector<double> tilts;
    for (int i = 0; i < config.num_tilts; ++i)
      tilts.push_back(config.num_tilts == 1 ? 0.0
                                            : config.max_tilt_deg * i / (config.num_tilts - 1));
    if (config.allow_side_grasps && (tilts.empty() || tilts.back() < 90.0 - 1e-9))
      tilts.push_back(90.0);
    Eigen::Vector3d to_object = center - input.robot_W;
    to_object -= to_object.dot(up) * up;
    const double cos_max_azimuth = std::cos(config.max_azimuth_from_robot_deg * kDegToRad);
    for (const double tilt : tilts) {
      const int azimuths = tilt < 1e-9 ? 1 : config.num_azimuths;
      for (int j = 0; j < azimuths; ++j) {
        const double psi = 2.0 * M_PI * j / azimuths;
        const Eigen::Vector3d h = std::cos(psi) * e1 + std::sin(psi) * e2;
        const double th = tilt * kDegToRad;
        const Eigen::Vector3d a = (-std::cos(th) * up + std::sin(th) * h).normalized();
        // Reachability rule (header comment).
        bool reachable = a.dot(up) <= 1e-9;
        const Eigen::Vector3d a_h = a - a.dot(up) * up;
        if (reachable && a_h.norm() > 1e-6 && to_object.norm() > 1e-6)
          reachable = a_h.normalized().dot(to_object.normalized()) >= cos_max_azimuth - 1e-12;
        const Eigen::Vector3d b1 = anyOrthogonal(a);
        const Eigen::Vector3d axis0 = majorAxis(obj, center, b1, a.cross(b1));
        const Eigen::Vector3d axis1 = a.cross(axis0);
        for (int k = 0; k < config.num_closing_angles; ++k) {
          const double phi = M_PI * k / config.num_closing_angles;
          const Eigen::Vector3d y = std::cos(phi) * axis0 + std::sin(phi) * axis1;
          Orientation o;
          o.R.col(0) = y.cross(a);
          o.R.col(1) = y;
          o.R.col(2) = a;
          o.tilt_deg = tilt;
          o.reachable = reachable;
          orientations.push_back(o);
        }
      }
    }
  }

  // ---- 4-6. Per orientation: slabs, contacts, rejections.
  const double cos_cone = std::cos(std::atan(config.friction_coefficient));
  const double max_contact_width = gripper.max_width_m - 2.0 * config.min_clearance_m;
  const double wsum = config.weight_antipodal + config.weight_centring + config.weight_clearance +
                      config.weight_top_down;
  const double sweep = config.pregrasp_distance_m;
  const float hx = static_cast<float>(gripper.pad_half_m.x());
  const float hz = static_cast<float>(gripper.pad_half_m.z());
  const float step = static_cast<float>(config.position_step_m);
  const float band = static_cast<float>(config.contact_band_m);
  const double scene_margin = config.collision_margin_m + kMarginSlack_m;
  const double object_margin = config.object_margin_m + kMarginSlack_m;
  const double scene_reach = std::max(scene_margin, config.clearance_scale_m);

  std::vector<Eigen::Vector3f> obj_L(obj.size()), obj_nL(obj.size()), uvw(obj.size());
  std::vector<Eigen::Vector3f> scene_L(scene.size());
  ColumnGrid slab_grid, object_grid, scene_grid;
  std::vector<int> slab;
  std::vector<Accepted> accepted;
  int num_antipodal = 0, num_in_aperture = 0, num_reachable = 0;
  int num_collision_tested = 0;  // holding, and with keep_not_holding the others too
  int hit_plane = 0, hit_object = 0, hit_scene = 0;
  double narrowest_antipodal = kInf;

  for (const Orientation& o : orientations) {
    const Eigen::Matrix3f Rt = o.R.transpose().cast<float>();
    const Eigen::Vector3f cf = center.cast<float>();
    Eigen::Vector3f lo_L = Eigen::Vector3f::Constant(std::numeric_limits<float>::max());
    Eigen::Vector3f hi_L = -lo_L;
    for (std::size_t i = 0; i < obj.size(); ++i) {
      obj_L[i] = Rt * (obj[i] - cf);
      obj_nL[i] = Rt * obj_n[i];
      lo_L = lo_L.cwiseMin(obj_L[i]);
      hi_L = hi_L.cwiseMax(obj_L[i]);
      uvw[i] = {obj_L[i].x(), obj_L[i].z(), obj_L[i].y()};  // slabs: cells in (x, z), sorted by y
    }
    slab_grid.build(uvw, 0.005f, /*sort_w=*/false);
    object_grid.build(obj_L, 0.01f);
    for (std::size_t i = 0; i < scene.size(); ++i) scene_L[i] = Rt * (scene[i] - cf);
    scene_grid.build(scene_L, 0.01f);

    const int kx0 = static_cast<int>(std::ceil(lo_L.x() / step));
    const int kx1 = static_cast<int>(std::floor(hi_L.x() / step));
    const int kz0 = static_cast<int>(std::ceil(lo_L.z() / step));
    const int kz1 = static_cast<int>(std::floor(hi_L.z() / step));
    for (int kx = kx0; kx <= kx1; ++kx)
      for (int kz = kz0; kz <= kz1; ++kz) {
        const float x0 = kx * step, z0 = kz * step;
        // 4. The points between the pads and their extent along y.
        slab.clear();
        float ymin = std::numeric_limits<float>::max(), ymax = -ymin;
        slab_grid.query(x0 - hx, x0 + hx, z0 - hz, z0 + hz, -1e9f, 1e9f,
                        [&](const Eigen::Vector3f& p, int id) {  // all y: unsorted cells
                          slab.push_back(id);
                          ymin = std::min(ymin, p.z());
                          ymax = std::max(ymax, p.z());
                          return true;
                        });
        if (static_cast<int>(slab.size()) < config.min_slab_points) continue;
        ++plan.num_evaluated;
        // Contact patches: mean normal (facing its pad) and centroid.
        // Each patch also counts its points whose own normal lies in the cone: at a box's edge
        // the two faces' normals average to one that does, while no point of either face does.
        Eigen::Vector3d pt = Eigen::Vector3d::Zero(), pf = pt, nt = pt, nf = pt;
        int ct = 0, cfn = 0, nt_count = 0, nf_count = 0, nt_in = 0, nf_in = 0;
        for (const int id : slab) {
          const Eigen::Vector3f& q = obj_L[static_cast<std::size_t>(id)];
          const Eigen::Vector3f& n = obj_nL[static_cast<std::size_t>(id)];
          const bool has_n = n.squaredNorm() > 0.25f;
          const bool in_cone = has_n && std::abs(n.y()) >= cos_cone * n.norm();
          if (q.y() <= ymin + band) {
            pt += q.cast<double>();
            ++ct;
            if (has_n) {
              nt += (n.y() > 0 ? -n : n).cast<double>();
              ++nt_count;
              nt_in += in_cone;
            }
          }
          if (q.y() >= ymax - band) {
            pf += q.cast<double>();
            ++cfn;
            if (has_n) {
              nf += (n.y() < 0 ? -n : n).cast<double>();
              ++nf_count;
              nf_in += in_cone;
            }
          }
        }
        pt /= ct;
        pf /= cfn;
        const double share_in_cone =
            std::min(nt_count > 0 ? static_cast<double>(nt_in) / nt_count : 0.0,
                     nf_count > 0 ? static_cast<double>(nf_in) / nf_count : 0.0);
        const double contact_width = ymax - ymin;
        // 5. Antipodal: patch normals and the contact line within the friction cone of y.
        double min_cos = -1.0;
        if (nt.norm() > 1e-9 && nf.norm() > 1e-9 && (pf - pt).norm() > 1e-9) {
          nt.normalize();
          nf.normalize();
          const Eigen::Vector3d d = (pf - pt).normalized();
          min_cos = std::min({-nt.y(), nf.y(), -d.dot(nt), d.dot(nf)});
        }
        if (min_cos < cos_cone || share_in_cone < config.min_patch_share_in_cone) {
          ++plan.num_not_antipodal;
          continue;
        }
        ++num_antipodal;
        narrowest_antipodal = std::min(narrowest_antipodal, contact_width);
        if (contact_width > max_contact_width) {
          ++plan.num_too_wide;
          continue;
        }
        ++num_in_aperture;
        if (!o.reachable) {
          ++plan.num_unreachable;
          continue;
        }
        ++num_reachable;
        const Eigen::Vector3d g_L(x0, 0.5 * (ymin + ymax), z0);
        Eigen::Isometry3d X_WG = Eigen::Isometry3d::Identity();
        X_WG.linear() = o.R;
        X_WG.translation() = center + o.R * g_L;
        // The hold rule: the weight through the pads' friction, its torque about the closing axis
        // through their torsional friction.
        double torque = 0.0;
        bool holds = true;
        if (hold_rule) {
          torque = std::abs((com - X_WG.translation()).cross(-weight_n * up).dot(o.R.col(1)));
          if (weight_n > max_weight_n || torque > max_torque_nm) {
            ++plan.num_not_holding;
            if (!config.keep_not_holding) continue;
            holds = false;
          }
        }
        ++num_collision_tested;
        // 6. Collisions of the swept gripper at the open width.
        const double width =
            std::min(gripper.max_width_m, contact_width + 2.0 * config.clearance_m);
        const Parts parts = gripperParts(gripper, width, sweep);
        if (input.support_W &&
            partsPlaneDistance(parts, X_WG, *input.support_W) < config.collision_margin_m) {
          ++plan.num_colliding;
          ++hit_plane;
          continue;
        }
        // Visits the points near each part (inflated by `reach`), in the orientation's frame.
        const auto sweepQuery = [&](const ColumnGrid& grid, double reach, auto&& on_distance) {
          const Eigen::Vector3d gd = g_L;
          const auto visit = [&](const Eigen::Vector3f& q, int) {
            return on_distance(partsDistance(parts, q.cast<double>() - gd));
          };
          const auto f = [](double v) { return static_cast<float>(v); };
          for (int i = 0; i < 5; ++i) {
            const Eigen::Vector3d l = parts.lo[i] + gd, h = parts.hi[i] + gd;
            if (!grid.query(f(l.x() - reach), f(h.x() + reach), f(l.y() - reach), f(h.y() + reach),
                            f(l.z() - reach), f(h.z() + reach), visit))
              return false;
          }
          const double r = parts.cyl_radius + reach;
          return grid.query(f(gd.x() - r), f(gd.x() + r), f(gd.y() - r), f(gd.y() + r),
                            f(gd.z() + parts.cyl_zlo - reach), f(gd.z() + parts.cyl_zhi + reach),
                            visit);
        };
        if (!sweepQuery(object_grid, object_margin, [&](double d) { return d > object_margin; })) {
          ++plan.num_colliding;
          ++hit_object;
          continue;
        }
        double min_obstacle = kInf;
        if (!sweepQuery(scene_grid, scene_reach, [&](double d) {
              min_obstacle = std::min(min_obstacle, d);
              return d > scene_margin;
            })) {
          ++plan.num_colliding;
          ++hit_scene;
          continue;
        }
        // 7. Score. The pad's inset: the pad centre's distance to the object's extreme points
        // along z within the pads' width and along x within their height (slab grid cells:
        // u = x, v = z, w = y). Both regions hold the slab's points.
        constexpr float kBig = std::numeric_limits<float>::max();
        float zlo = kBig, zhi = -kBig, xlo = kBig, xhi = -kBig;
        slab_grid.query(x0 - hx, x0 + hx, lo_L.z() - step, hi_L.z() + step, -1e9f, 1e9f,
                        [&](const Eigen::Vector3f& p, int) {
                          zlo = std::min(zlo, p.y());
                          zhi = std::max(zhi, p.y());
                          return true;
                        });
        slab_grid.query(lo_L.x() - step, hi_L.x() + step, z0 - hz, z0 + hz, -1e9f, 1e9f,
                        [&](const Eigen::Vector3f& p, int) {
                          xlo = std::min(xlo, p.x());
                          xhi = std::max(xhi, p.x());
                          return true;
                        });
        GraspCandidate c;
        c.pad_inset_m = std::min({z0 - zlo, zhi - z0, x0 - xlo, xhi - x0});
        c.X_WG = X_WG;
        c.X_WG_pregrasp = X_WG * Eigen::Translation3d(0.0, 0.0, -sweep);
        c.width_m = width;
        c.contact_width_m = contact_width;
        c.antipodal = std::clamp((min_cos - cos_cone) / std::max(1e-12, 1.0 - cos_cone), 0.0, 1.0);
        c.centring = std::max(0.0, 1.0 - g_L.norm() / config.centring_scale_m);
        c.clearance = std::min(1.0, min_obstacle / config.clearance_scale_m);
        c.top_down = std::max(0.0, std::cos(o.tilt_deg * kDegToRad));
        c.score = (config.weight_antipodal * c.antipodal + config.weight_centring * c.centring +
                   config.weight_clearance * c.clearance + config.weight_top_down * c.top_down) /
                  wsum;
        c.contact_thumb_W = center + o.R * pt;
        c.contact_finger_W = center + o.R * pf;
        c.normal_thumb_W = o.R * nt;
        c.normal_finger_W = o.R * nf;
        c.tilt_deg = o.tilt_deg;
        c.min_obstacle_distance_m = min_obstacle;
        c.weight_torque_nm = torque;
        c.holds = holds;
        accepted.push_back({c, X_WG.translation()});
      }
  }
  plan.num_accepted = static_cast<int>(accepted.size());

  // ---- 8. Best first, near-duplicates skipped; grasps failing the hold rule (keep_not_holding)
  // after every grasp that holds; among each, grasps with less than clearance_m of room
  // (min_clearance_m) only after every grasp with the full room, and among each of those, grasps
  // with less than min_pad_inset_m of pad inside the object's outline after the others.
  const double roomy_width = gripper.max_width_m - 2.0 * config.clearance_m;
  const auto tier = [&](const GraspCandidate& c) {
    return 4 * !c.holds + 2 * (c.contact_width_m > roomy_width) +
           (c.pad_inset_m < config.min_pad_inset_m);
  };
  std::stable_sort(accepted.begin(), accepted.end(), [&](const Accepted& a, const Accepted& b) {
    const int ta = tier(a.c), tb = tier(b.c);
    return ta != tb ? ta < tb : a.c.score > b.c.score;
  });
  const double cos_dup = std::cos(config.duplicate_angle_deg * kDegToRad);
  for (const Accepted& a : accepted) {
    if (static_cast<int>(plan.candidates.size()) >= config.max_candidates) break;
    bool duplicate = false;
    for (const GraspCandidate& k : plan.candidates) {
      if ((k.X_WG.translation() - a.g_W).norm() < config.duplicate_distance_m &&
          k.X_WG.linear().col(2).dot(a.c.X_WG.linear().col(2)) > cos_dup &&
          std::abs(k.X_WG.linear().col(1).dot(a.c.X_WG.linear().col(1))) > cos_dup) {
        duplicate = true;
        break;
      }
    }
    if (!duplicate) plan.candidates.push_back(a.c);
  }

  std::ostringstream os;
  os.precision(3);
  if (!plan.candidates.empty()) {
    os << plan.candidates.size() << " grasps kept of " << plan.num_accepted << " accepted, "
       << plan.num_evaluated << " evaluated (" << plan.num_not_antipodal << " not antipodal, "
       << plan.num_too_wide << " too wide, " << plan.num_unreachable << " unreachable, "
       << plan.num_not_holding << (config.keep_not_holding ? " not holding (ranked last), " : " not holding, ")
       << plan.num_colliding << " colliding)";
    if (plan.num_object_below_support > 0)
      os << "; " << plan.num_object_below_support << " object points below the support dropped";
    return finish(GraspPlanStatus::kPlanned, os.str());
  }
  if (plan.num_evaluated == 0) {
    os << "no candidate pose has " << config.min_slab_points
       << " object points between the pads (object of " << plan.num_object_points << " points)";
  } else if (num_antipodal == 0) {
    os << "no antipodal contact pair: all " << plan.num_evaluated
       << " candidates have a contact outside the friction cone ("
       << std::atan(config.friction_coefficient) / kDegToRad << " deg)";
  } else if (num_in_aperture == 0) {
    os << "object wider than the aperture: all " << num_antipodal
       << " antipodal contact pairs are wider than " << max_contact_width
       << " m (max width minus 2 x clearance); the narrowest is " << narrowest_antipodal << " m";
  } else if (num_reachable == 0) {
    os << "all " << num_in_aperture
       << " candidates within the aperture are unreachable (from below the support or from the "
          "far side of the object)";
  } else if (num_collision_tested == 0) {
    os << "no grasp holds the object: its estimated " << plan.estimated_mass_kg << " kg (at "
       << config.assumed_density_kg_m3 << " kg/m^3) ";
    if (weight_n > max_weight_n)
      os << "weigh more than the pads' friction holds (" << max_weight_n / kGravity << " kg)";
    else
      os << "turn in the jaws at all " << num_reachable
         << " reachable candidates (torque about the closing axis above " << max_torque_nm
         << " N m)";
  } else {
    os << "all " << num_collision_tested << (config.keep_not_holding ? " reachable" : " holding")
       << " candidates collide (" << hit_scene
       << " with the scene, " << hit_plane << " with the support plane, " << hit_object
       << " with the object on the approach)";
    if (config.keep_not_holding && plan.num_not_holding > 0)
      os << "; " << plan.num_not_holding << " of them fail the hold rule";
  }
  if (plan.num_object_below_support > 0)
    os << "; " << plan.num_object_below_support << " object points below the support dropped";
  return finish(GraspPlanStatus::kNoCandidate, os.str());
}

}  // namespace nudge::grasp
