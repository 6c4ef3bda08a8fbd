#pragma once
// Synthetic data for the geometry tests: a tiny ray caster that renders analytic shapes into an
// RgbdFrame (with the true normal of every pixel), and samplers of noisy points on primitives.
// Everything draws from nudge::Rng, so a seed fixes the data on every platform.

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/core.hpp>
#include <vector>

#include "nudge/core/rgbd_frame.hpp"
#include "nudge/core/rng.hpp"

namespace nudge::testing {

/// An analytic shape in the world frame W.
struct Shape {
  enum class Kind { kPlane, kSphere, kBox, kCylinder } kind = Kind::kPlane;
  /// plane normal / sphere centre / box min corner / cylinder bottom centre
  Eigen::Vector3d a = Eigen::Vector3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();  ///< box max corner / cylinder top centre
  double s = 0.0;  ///< plane offset d (n.x + d = 0) / sphere radius / cylinder radius

  static Shape plane(const Eigen::Vector3d& n, double d) {
    return {Kind::kPlane, n.normalized(), Eigen::Vector3d::Zero(), d};
  }
  static Shape sphere(const Eigen::Vector3d& c, double r) {
    return {Kind::kSphere, c, Eigen::Vector3d::Zero(), r};
  }
  static Shape box(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) { return {Kind::kBox, lo, hi, 0.0}; }
  /// A solid vertical (z-axis) cylinder standing at `bottom` with radius r and height h.
  static Shape cylinder(const Eigen::Vector3d& bottom, double r, double h) {
    return {Kind::kCylinder, bottom, bottom + Eigen::Vector3d(0, 0, h), r};
  }

  /// Ray parameter t > 0 of the first hit of o + t d, or +inf; writes the outward normal.
  double intersect(const Eigen::Vector3d& o, const Eigen::Vector3d& d, Eigen::Vector3d& n) const {
    constexpr double kInf = std::numeric_limits<double>::infinity();
    switch (kind) {
      case Kind::kPlane: {
        const double den = a.dot(d);
        if (std::abs(den) < 1e-12) return kInf;
        const double t = -(a.dot(o) + s) / den;
        n = a;
        return t > 0 ? t : kInf;
      }
      case Kind::kSphere: {
        const Eigen::Vector3d oc = o - a;
        const double A = d.squaredNorm(), B = oc.dot(d), C = oc.squaredNorm() - s * s;
        const double disc = B * B - A * C;
        if (disc < 0) return kInf;
        const double t = (-B - std::sqrt(disc)) / A;
        if (t <= 0) return kInf;
        n = (o + t * d - a).normalized();
        return t;
      }
      case Kind::kBox: {
        double t0 = -kInf, t1 = kInf;
        int axis = -1;
        double sign = 0;
        for (int k = 0; k < 3; ++k) {
          if (std::abs(d[k]) < 1e-15) {
            if (o[k] < a[k] || o[k] > b[k]) return kInf;
            continue;
          }
          double ta = (a[k] - o[k]) / d[k], tb = (b[k] - o[k]) / d[k];
          double sg = -1;
          if (ta > tb) {
            std::swap(ta, tb);
            sg = 1;
          }
          if (ta > t0) {
            t0 = ta;
            axis = k;
            sign = sg;
          }
          t1 = std::min(t1, tb);
        }
        if (t0 > t1 || t0 <= 0 || axis < 0) return kInf;
        n = Eigen::Vector3d::Zero();
        n[axis] = sign;
        return t0;
      }
      case Kind::kCylinder: {
        double best = kInf;
        // Side: |(o + t d - a)_xy| = s, within the height.
        const Eigen::Vector2d oc = (o - a).head<2>(), dd = d.head<2>();
        const double A = dd.squaredNorm(), B = oc.dot(dd), C = oc.squaredNorm() - s * s;
        const double disc = B * B - A * C;
        if (A > 1e-15 && disc >= 0) {
          for (double t : {(-B - std::sqrt(disc)) / A, (-B + std::sqrt(disc)) / A}) {
            const double z = o.z() + t * d.z();
            if (t > 0 && t < best && z >= a.z() && z <= b.z()) {
              best = t;
              const Eigen::Vector2d r = oc + t * dd;
              n = Eigen::Vector3d(r.x(), r.y(), 0.0).normalized();
            }
          }
        }
        // Caps.
        if (std::abs(d.z()) > 1e-15) {
          for (double zc : {a.z(), b.z()}) {
            const double t = (zc - o.z()) / d.z();
            if (t > 0 && t < best && (oc + t * dd).squaredNorm() <= s * s) {
              best = t;
              n = Eigen::Vector3d(0, 0, zc == b.z() ? 1.0 : -1.0);
            }
          }
        }
        return best;
      }
    }
    return kInf;
  }
};

/// A rendered frame plus the true unit normal (in W) of every pixel (zero where nothing is hit).
struct Rendered {
  RgbdFrame frame;
  std::vector<Eigen::Vector3d> normal_W;  ///< row-major, width * height
  std::vector<int> shape_id;              ///< row-major, -1 where nothing is hit
};

/// Renders `shapes` seen from X_WC with Gaussian depth noise of `sigma_m` (0 = none). Colour is
/// a per-shape grey level (BGR).
inline Rendered render(const std::vector<Shape>& shapes, const CameraModel& camera,
                       const Eigen::Isometry3d& X_WC, double sigma_m, Rng& rng) {
  Rendered out;
  out.frame.camera = camera;
  out.frame.X_WC = X_WC;
  out.frame.depth_m = cv::Mat(camera.height, camera.width, CV_32FC1, cv::Scalar(0));
  out.frame.color = cv::Mat(camera.height, camera.width, CV_8UC3, cv::Scalar(0, 0, 0));
  out.normal_W.assign(static_cast<std::size_t>(camera.width) * camera.height, Eigen::Vector3d::Zero());
  out.shape_id.assign(out.normal_W.size(), -1);
  const Eigen::Vector3d o = X_WC.translation();
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      // Ray with unit z in C: the ray parameter is the depth.
      const Eigen::Vector3d d = X_WC.linear() * camera.backProject(u, v, 1.0);
      double best = std::numeric_limits<double>::infinity();
      Eigen::Vector3d n_best = Eigen::Vector3d::Zero();
      int id = -1;
      for (std::size_t k = 0; k < shapes.size(); ++k) {
        Eigen::Vector3d n;
        const double t = shapes[k].intersect(o, d, n);
        if (t < best) {
          best = t;
          n_best = n;
          id = static_cast<int>(k);
        }
      }
      if (id < 0) continue;
      const std::size_t cell = static_cast<std::size_t>(v) * camera.width + u;
      if (n_best.dot(d) > 0) n_best = -n_best;  // the visible side faces the camera
      out.normal_W[cell] = n_best;
      out.shape_id[cell] = id;
      out.frame.depth_m.at<float>(v, u) = static_cast<float>(best + (sigma_m > 0 ? rng.normal(0.0, sigma_m) : 0.0));
      const auto grey = static_cast<uchar>(40 + 30 * id);
      out.frame.color.at<cv::Vec3b>(v, u) = cv::Vec3b(grey, static_cast<uchar>(grey / 2), 200);
    }
  }
  return out;
}

/// A camera at `eye` looking at `target`, image y axis roughly along -up (camera frame: x right,
/// y down, z forward).
inline Eigen::Isometry3d lookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target,
                                const Eigen::Vector3d& up = Eigen::Vector3d::UnitZ()) {
  const Eigen::Vector3d z = (target - eye).normalized();
  const Eigen::Vector3d x = z.cross(up).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear().col(0) = x;
  X.linear().col(1) = y;
  X.linear().col(2) = z;
  X.translation() = eye;
  return X;
}

/// Uniform random unit vector.
inline Eigen::Vector3d randomUnit(Rng& rng) {
  Eigen::Vector3d v(rng.normal(), rng.normal(), rng.normal());
  while (v.norm() < 1e-6) v = Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal());
  return v.normalized();
}

/// Uniform random rotation (from a random unit quaternion).
inline Eigen::Matrix3d randomRotation(Rng& rng) {
  Eigen::Quaterniond q(rng.normal(), rng.normal(), rng.normal(), rng.normal());
  q.normalize();
  return q.toRotationMatrix();
}

/// Isotropic Gaussian noise vector with standard deviation sigma per axis.
inline Eigen::Vector3d noise3(Rng& rng, double sigma) {
  return Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal()) * sigma;
}

/// Uniform point in the axis-aligned box [lo, hi].
inline Eigen::Vector3d uniformInBox(Rng& rng, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  return Eigen::Vector3d(rng.uniform(lo.x(), hi.x()), rng.uniform(lo.y(), hi.y()),
                         rng.uniform(lo.z(), hi.z()));
}

/// Angle between two directions in degrees, sign-agnostic (0..90).
inline double axisAngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const double c = std::min(1.0, std::abs(a.normalized().dot(b.normalized())));
  return std::acos(c) * 180.0 / M_PI;
}

/// Angle between two directions in degrees (0..180).
inline double angleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const double c = std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0);
  return std::acos(c) * 180.0 / M_PI;
}

/// Median of a copy of v (v non-empty).
inline double median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

}  // namespace nudge::testing
