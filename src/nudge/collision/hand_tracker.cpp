#include "nudge/collision/hand_tracker.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "nudge/core/check.hpp"

namespace nudge::collision {
namespace {

constexpr double kDegToRad = M_PI / 180.0;
constexpr unsigned char kBlue = 1;
constexpr unsigned char kRed = 2;
/// Model points closer than this to the camera plane are not projected [m] (a real camera sees
/// nothing in its first centimetres, and the projection would explode).
constexpr double kNearZ = 0.02;
/// Sub-pixel bits of the polygons drawn into the mask (cv::fillConvexPoly's shift).
constexpr int kShift = 4;

Eigen::Matrix3d expRotation(const Eigen::Vector3d& r) {
  const double a = r.norm();
  if (a < 1e-12) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(a, r / a).toRotationMatrix();
}

Eigen::Vector3d logRotation(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.angle() * aa.axis();
}

/// Rotation angle of R [rad], in [0, pi].
double rotationAngle(const Eigen::Matrix3d& R) {
  return std::acos(std::clamp((R.trace() - 1.0) / 2.0, -1.0, 1.0));
}

bool finitePose(const Eigen::Isometry3d& X) { return X.matrix().allFinite(); }

/// Pixel of p_C (no check of z).
inline Eigen::Vector2d projectPoint(const CameraModel& cam, const Eigen::Vector3d& p_C) {
  return {cam.fx * p_C.x() / p_C.z() + cam.cx, cam.fy * p_C.y() / p_C.z() + cam.cy};
}

/// Everything the cues read from one frame, computed once per frame (§5.1.1's "camera images"):
/// colour classes and the smoothed colour structure tensor inside a region of interest.
struct FrameData {
  CameraModel camera;
  cv::Rect roi;     ///< where classes and tensor are defined (image pixels)
  cv::Mat classes;  ///< CV_8UC1 of roi's size: kBlue / kRed bits
  cv::Mat tensor;   ///< CV_32FC3 of roi's size: smoothed (Txx, Txy, Tyy)
  cv::Mat depth;    ///< CV_32FC1 of the image, or empty
  bool has_depth = false;
  bool marker_found = false;
  Eigen::Vector3d marker_C = Eigen::Vector3d::Zero();
  Eigen::Vector2d marker_px = Eigen::Vector2d::Zero();
  double blue_ref_area_px = 1;  ///< q2's reference: the pads' projected area at the prior

  bool inImage(int u, int v) const {
    return u >= 0 && v >= 0 && u < camera.width && v < camera.height;
  }
  bool inRoi(int u, int v) const {
    return u >= roi.x && v >= roi.y && u < roi.x + roi.width && v < roi.y + roi.height;
  }
  /// Bilinear interpolation cell of (x, y) in ROI coordinates; false outside the ROI. Bilinear
  /// rather than nearest-pixel lookups make the rating continuous in the pose, which the
  /// refinement's small steps need.
  bool cell(double x, double y, int& x0, int& y0, float& fx, float& fy) const {
    const double rx = x - roi.x, ry = y - roi.y;
    if (!(rx >= 0.0 && ry >= 0.0 && rx < roi.width - 1 && ry < roi.height - 1)) return false;
    x0 = static_cast<int>(rx);
    y0 = static_cast<int>(ry);
    fx = static_cast<float>(rx - x0);
    fy = static_cast<float>(ry - y0);
    return true;
  }
  /// Share of blue at (x, y), bilinear over the four pixels around it.
  float blueAt(double x, double y) const {
    int x0, y0;
    float fx, fy;
    if (!cell(x, y, x0, y0, fx, fy)) return 0.0f;
    const unsigned char* r0 = classes.ptr<unsigned char>(y0) + x0;
    const unsigned char* r1 = classes.ptr<unsigned char>(y0 + 1) + x0;
    auto b = [](unsigned char v) { return (v & kBlue) ? 1.0f : 0.0f; };
    return (1 - fy) * ((1 - fx) * b(r0[0]) + fx * b(r0[1])) +
           fy * ((1 - fx) * b(r1[0]) + fx * b(r1[1]));
  }
  /// The smoothed structure tensor at (x, y), bilinear.
  cv::Vec3f tensorAt(double x, double y) const {
    int x0, y0;
    float fx, fy;
    if (!cell(x, y, x0, y0, fx, fy)) return cv::Vec3f(0, 0, 0);
    const cv::Vec3f* r0 = tensor.ptr<cv::Vec3f>(y0) + x0;
    const cv::Vec3f* r1 = tensor.ptr<cv::Vec3f>(y0 + 1) + x0;
    return (1 - fy) * ((1 - fx) * r0[0] + fx * r0[1]) + fy * ((1 - fx) * r1[0] + fx * r1[1]);
  }
  double occlusion_margin_m = std::numeric_limits<double>::infinity();
  /// True where the measured depth at (u, v) lies in front of a model point at depth z by more
  /// than the margin: something the model does not know (the grasped object) hides the point.
  bool hiddenByScene(int u, int v, double z) const {
    if (!has_depth) return false;
    const float zm = depth.at<float>(v, u);
    return zm > 0.0f && zm < z - occlusion_margin_m;
  }
};

/// Colour classes (kBlue for the pads, kRed for the marker, as `wanted` asks) of the ROI by
/// opponent chroma, hue and saturation, written into `classes` (CV_8UC1, reused). The tests of
/// HandTrackerConfig's colour fields are done on the unnormalized chroma (a, b) * V, squared,
/// without division or root: |(a, b)| >= s_min  <=>  |(a, b) V|^2 >= (s_min V)^2, and
/// cos(hue - h) >= cos(tol)  <=>  (a, b) V . h >= 0 and ((a, b) V . h)^2 >= |(a, b) V|^2
/// cos^2(tol).
void classifyColors(const cv::Mat& bgr_roi, const HandTrackerConfig& c, unsigned char wanted,
                    cv::Mat& classes) {
  classes.create(bgr_roi.size(), CV_8UC1);
  classes.setTo(0);
  const float min_sat2 = static_cast<float>(c.min_saturation * c.min_saturation);
  const float min_value = static_cast<float>(255.0 * c.min_value);
  const double cos_tol = std::cos(c.hue_tolerance_deg * kDegToRad);
  const float cos2_tol = static_cast<float>(cos_tol * cos_tol);
  const float blue_a = static_cast<float>(std::cos(c.blue_hue_deg * kDegToRad));
  const float blue_b = static_cast<float>(std::sin(c.blue_hue_deg * kDegToRad));
  const float red_a = static_cast<float>(std::cos(c.red_hue_deg * kDegToRad));
  const float red_b = static_cast<float>(std::sin(c.red_hue_deg * kDegToRad));
  const bool want_blue = (wanted & kBlue) != 0, want_red = (wanted & kRed) != 0;
  constexpr float kHalfSqrt3 = 0.8660254f;
  for (int y = 0; y < bgr_roi.rows; ++y) {
    const unsigned char* in = bgr_roi.ptr<unsigned char>(y);
    unsigned char* out = classes.ptr<unsigned char>(y);
    for (int x = 0; x < bgr_roi.cols; ++x) {
      const float B = in[3 * x], G = in[3 * x + 1], R = in[3 * x + 2];
      const float M = std::max(R, std::max(G, B));
      if (M < min_value) continue;
      const float a = R - 0.5f * (G + B);
      const float b = kHalfSqrt3 * (G - B);
      const float s2 = a * a + b * b;
      if (s2 < min_sat2 * M * M) continue;
      const float db = a * blue_a + b * blue_b;
      const float dr = a * red_a + b * red_b;
      if (want_blue && db >= 0.0f && db * db >= s2 * cos2_tol) {
        out[x] = kBlue;
      } else if (want_red && dr >= 0.0f && dr * dr >= s2 * cos2_tol) {
        out[x] = kRed;
      }
    }
  }
}

/// Di Zenzo's colour structure tensor sum_c grad(I_c) grad(I_c)^T of the ROI (intensities on the
/// [0, 1] scale, gradients per pixel), Gaussian-smoothed, into `tensor` (CV_32FC3 Txx, Txy, Tyy);
/// gx and gy are scratch buffers, reused across frames.
void colorTensor(const cv::Mat& bgr_roi, double sigma_px, cv::Mat& gx, cv::Mat& gy,
                 cv::Mat& tensor) {
  // Sobel's 3x3 kernel responds 8 to a unit slope per pixel; 1 / (8 * 255) gives [0, 1] per px.
  const double scale = 1.0 / (8.0 * 255.0);
  cv::Sobel(bgr_roi, gx, CV_32F, 1, 0, 3, scale);
  cv::Sobel(bgr_roi, gy, CV_32F, 0, 1, 3, scale);
  tensor.create(bgr_roi.size(), CV_32FC3);
  for (int y = 0; y < bgr_roi.rows; ++y) {
    const float* px = gx.ptr<float>(y);
    const float* py = gy.ptr<float>(y);
    cv::Vec3f* t = tensor.ptr<cv::Vec3f>(y);
    for (int x = 0; x < bgr_roi.cols; ++x) {
      float xx = 0, xy = 0, yy = 0;
      for (int ch = 0; ch < 3; ++ch) {
        const float a = px[3 * x + ch], b = py[3 * x + ch];
        xx += a * a;
        xy += a * b;
        yy += b * b;
      }
      t[x] = cv::Vec3f(xx, xy, yy);
    }
  }
  if (sigma_px > 0) cv::GaussianBlur(tensor, tensor, cv::Size(0, 0), sigma_px);
}

/// Nearest pixel index of a coordinate (pixel centres at integers); faster than std::lround,
/// which the rating calls ~10^5 times per frame. Correct for |x| < 2^30.
inline int roundPx(double x) {
  const double y = x + 0.5;
  const int i = static_cast<int>(y);
  return y < i ? i - 1 : i;
}

/// An axis-aligned box of the hand model in G.
struct BoxG {
  Eigen::Vector3d centre;
  Eigen::Vector3d half;
};

/// True if the segment from `from` to just before `to` passes through `box` (slab test; all in G).
inline bool segmentHitsBox(const Eigen::Vector3d& from, const Eigen::Vector3d& to,
                           const BoxG& box) {
  double t_enter = 0.0, t_exit = 1.0 - 1e-6;
  for (int i = 0; i < 3; ++i) {
    const double o = from[i] - box.centre[i], d = to[i] - from[i];
    if (std::abs(d) < 1e-15) {
      if (std::abs(o) > box.half[i]) return false;
      continue;
    }
    double t0 = (-box.half[i] - o) / d, t1 = (box.half[i] - o) / d;
    if (t0 > t1) std::swap(t0, t1);
    t_enter = std::max(t_enter, t0);
    t_exit = std::min(t_exit, t1);
    if (t_enter > t_exit) return false;
  }
  return true;
}

/// Sums of the cues over the model points of one hand configuration.
struct Rating {
  HandCues q;
  double pad_area_px = 0;  ///< visible projected pad area inside the image
};

/// The boxes of the hand model in G at jaw opening `width_m`: pad 0, pad 1, link 0, link 1, palm.
std::array<BoxG, 5> handBoxes(const HandModel& hand, double width_m) {
  std::array<BoxG, 5> boxes;
  for (int jaw = 0; jaw < 2; ++jaw) {
    const double s = jaw == 0 ? -1.0 : 1.0;
    boxes[static_cast<std::size_t>(jaw)] = {hand.fingertipCenter(jaw, width_m),
                                            hand.fingertip_half_m};
    boxes[static_cast<std::size_t>(2 + jaw)] = {
        Eigen::Vector3d(0.0, s * (0.5 * width_m + hand.finger_half_m.y()), hand.finger_center_z_m),
        hand.finger_half_m};
  }
  boxes[4] = {Eigen::Vector3d(0.0, 0.0, hand.palm_center_z_m), hand.palm_half_m};
  return boxes;
}

/// True if boxes a and b (handBoxes() indices) belong to different jaws.
inline bool otherJaw(int a, int b) { return a < 4 && b < 4 && a % 2 != b % 2; }

/// The model points of one hand box that the camera sees, found once per frame at the prior
/// configuration and used for every particle (the particles differ from the prior by a few
/// millimetres and degrees, which changes which faces and edges are visible only at grazing
/// angles): its visible faces with their unoccluded grid samples and its silhouette edges
/// (between a visible and a hidden face) with their unoccluded outline samples. Points are
/// relative to the box centre, in G. Occluders here are the boxes of the same jaw and the palm
/// (seen from above, a finger link covers the pad's upper face and part of its sides); the other
/// jaw is tested per particle in rate().
struct BoxTemplate {
  struct Edge {
    Eigen::Vector3d a, b;   ///< end points
    std::vector<double> t;  ///< visible samples at a + t (b - a)
  };
  struct Face {
    std::array<Eigen::Vector3d, 4> corners;  ///< in order around the face
    std::vector<Eigen::Vector3d> samples;    ///< visible grid samples
  };
  int box = 0;  ///< index into handBoxes()
  std::vector<Edge> edges;
  std::vector<Face> faces;
  double grid_cells = 1;  ///< samples of a full face (face_samples^2)
};

std::vector<BoxTemplate> buildTemplates(const HandTrackerConfig& c, const CameraModel& cam,
                                        const Eigen::Isometry3d& X_CG, double width_m) {
  std::vector<BoxTemplate> out;
  const Eigen::Vector3d o_G = X_CG.inverse().translation();  // camera centre in G
  const std::array<BoxG, 5> boxes = handBoxes(c.hand, width_m);
  const int S = c.face_samples;
  const int num_boxes = c.whole_hand_edges_and_depth ? 5 : 2;
  for (int bi = 0; bi < num_boxes; ++bi) {
    BoxTemplate tpl;
    tpl.box = bi;
    tpl.grid_cells = S * S;
    const BoxG& box = boxes[static_cast<std::size_t>(bi)];
    const Eigen::Vector3d& h = box.half;
    // Occluders fixed here: the box's own jaw and the palm, rigid relative to it. The other jaw
    // is tested per particle in rate(): seen along the closing axis one jaw hides the other, and
    // a turn by a degree or two uncovers it.
    auto hidden = [&](const Eigen::Vector3d& rel) {
      const Eigen::Vector3d p = box.centre + rel;
      if ((X_CG * p).z() < kNearZ) return true;
      for (int b = 0; b < 5; ++b)
        if (b != bi && !otherJaw(bi, b) &&
            segmentHitsBox(o_G, p, boxes[static_cast<std::size_t>(b)]))
          return true;
      return false;
    };
    // Face (k, side) faces the camera when the camera is beyond its plane.
    bool visible[3][2];
    for (int k = 0; k < 3; ++k) {
      visible[k][0] = o_G[k] < box.centre[k] - h[k];
      visible[k][1] = o_G[k] > box.centre[k] + h[k];
    }
    // Silhouette edges, the outline samples spread over them by projected length.
    std::vector<BoxTemplate::Edge> edges;
    std::vector<double> lengths;
    double perimeter = 0;
    for (int k = 0; k < 3; ++k) {
      const int i = (k + 1) % 3, j = (k + 2) % 3;
      for (int si = 0; si < 2; ++si) {
        for (int sj = 0; sj < 2; ++sj) {
          if (visible[i][si] == visible[j][sj]) continue;
          BoxTemplate::Edge e;
          e.a.setZero();
          e.a[i] = si ? h[i] : -h[i];
          e.a[j] = sj ? h[j] : -h[j];
          e.b = e.a;
          e.a[k] = -h[k];
          e.b[k] = h[k];
          const Eigen::Vector3d pa = X_CG * (box.centre + e.a), pb = X_CG * (box.centre + e.b);
          const double len = pa.z() >= kNearZ && pb.z() >= kNearZ
                                 ? (projectPoint(cam, pb) - projectPoint(cam, pa)).norm()
                                 : 0.0;
          edges.push_back(e);
          lengths.push_back(len);
          perimeter += len;
        }
      }
    }
    if (perimeter > 1e-6) {
      const double step = perimeter / c.outline_samples;
      double next = 0.5 * step, walked = 0;
      for (std::size_t ei = 0; ei < edges.size(); ++ei) {
        BoxTemplate::Edge& e = edges[ei];
        for (; next < walked + lengths[ei]; next += step) {
          const double t = (next - walked) / lengths[ei];
          if (!hidden(e.a + t * (e.b - e.a))) e.t.push_back(t);
        }
        walked += lengths[ei];
        if (!e.t.empty()) tpl.edges.push_back(e);
      }
    }
    // Visible faces and their unoccluded grid samples.
    for (int k = 0; k < 3; ++k) {
      for (int side = 0; side < 2; ++side) {
        if (!visible[k][side]) continue;
        const int i = (k + 1) % 3, j = (k + 2) % 3;
        Eigen::Vector3d f = Eigen::Vector3d::Zero();
        f[k] = side ? h[k] : -h[k];
        Eigen::Vector3d ei = Eigen::Vector3d::Zero(), ej = Eigen::Vector3d::Zero();
        ei[i] = h[i];
        ej[j] = h[j];
        BoxTemplate::Face face;
        face.corners = {f - ei - ej, f + ei - ej, f + ei + ej, f - ei + ej};
        for (int a = 0; a < S; ++a) {
          const double sa = (2.0 * (a + 0.5) / S) - 1.0;
          for (int b = 0; b < S; ++b) {
            const double sb = (2.0 * (b + 0.5) / S) - 1.0;
            const Eigen::Vector3d rel = f + sa * ei + sb * ej;
            if (!hidden(rel)) face.samples.push_back(rel);
          }
        }
        if (!face.samples.empty()) tpl.faces.push_back(face);
      }
    }
    out.push_back(std::move(tpl));
  }
  return out;
}

/// Rates one hand configuration X_CG, jaw width `width_m` on a frame (§5.1.1's q1..q5, q6), on
/// the visible model points of the templates.
Rating rate(const HandTrackerConfig& c, const FrameData& fd, const std::vector<BoxTemplate>& tpl,
            const Eigen::Isometry3d& X_CG, double width_m) {
  const CameraModel& cam = fd.camera;
  Rating out;
  // q1: 3-D distance of the particle's marker to the detected one.
  if (fd.marker_found) {
    const double d = (X_CG * c.hand.marker_p_G - fd.marker_C).norm();
    out.q.marker = 1.0 / (1.0 + d / c.marker_distance_scale_m);
  }
  const std::array<BoxG, 5> boxes = handBoxes(c.hand, width_m);
  const Eigen::Matrix3d& R = X_CG.linear();
  double area = 0, blue_area = 0;
  double edge_sum = 0, energy = 0, normal_energy = 0;
  int edge_n = 0;
  double depth_sum = 0;
  int depth_n = 0;
  const Eigen::Vector3d o_G = X_CG.inverse().translation();  // camera centre in G
  for (const BoxTemplate& t : tpl) {
    const bool pad = t.box < 2;
    const BoxG& box = boxes[static_cast<std::size_t>(t.box)];
    const Eigen::Vector3d centre_C = X_CG * box.centre;
    // The other jaw's pad and link may hide this box's points only if they come close to its
    // line of sight (bounding spheres); then each point is tested against them.
    std::array<const BoxG*, 2> occluders{nullptr, nullptr};
    int num_occluders = 0;
    if (t.box < 4) {
      const Eigen::Vector3d ray = box.centre - o_G;
      const double ray_len2 = std::max(ray.squaredNorm(), 1e-12);
      for (int b = 0; b < 4; ++b) {
        if (!otherJaw(t.box, b)) continue;
        const BoxG& other = boxes[static_cast<std::size_t>(b)];
        const double s = std::clamp((other.centre - o_G).dot(ray) / ray_len2, 0.0, 1.0);
        const double d = (o_G + s * ray - other.centre).norm();
        if (d < box.half.norm() + other.half.norm())
          occluders[static_cast<std::size_t>(num_occluders++)] = &other;
      }
    }
    auto hiddenByHand = [&](const Eigen::Vector3d& rel) {
      for (int i = 0; i < num_occluders; ++i)
        if (segmentHitsBox(o_G, box.centre + rel, *occluders[static_cast<std::size_t>(i)]))
          return true;
      return false;
    };
    auto toPixel = [&](const Eigen::Vector3d& rel, Eigen::Vector3d& p_C, Eigen::Vector2d& uv) {
      p_C = centre_C + R * rel;
      if (p_C.z() < kNearZ) return false;
      uv = projectPoint(cam, p_C);
      return true;
    };
    // q4, q5: the structure tensor along the silhouette, against the outline's normal.
    for (const BoxTemplate::Edge& e : t.edges) {
      Eigen::Vector3d pa, pb;
      Eigen::Vector2d ua, ub;
      if (!toPixel(e.a, pa, ua) || !toPixel(e.b, pb, ub)) continue;
      const double len = (ub - ua).norm();
      if (len < 1e-9) continue;
      const Eigen::Vector2d n(-(ub - ua).y() / len, (ub - ua).x() / len);
      for (double s : e.t) {
        // A projected line is a line; the sample keeps its fraction of the edge (perspective
        // moves it by a few per cent of the edge's length).
        const Eigen::Vector2d p = ua + s * (ub - ua);
        const int u = roundPx(p.x()), v = roundPx(p.y());
        if (!fd.inImage(u, v) || fd.hiddenByScene(u, v, pa.z() + s * (pb.z() - pa.z()))) continue;
        if (num_occluders > 0 && hiddenByHand(e.a + s * (e.b - e.a))) continue;
        ++edge_n;
        const cv::Vec3f tn = fd.tensorAt(p.x(), p.y());
        const double trace = tn[0] + tn[2];
        const double en =
            n.x() * n.x() * tn[0] + 2.0 * n.x() * n.y() * tn[1] + n.y() * n.y() * tn[2];
        edge_sum += std::min(1.0, std::sqrt(std::max(0.0, trace)) / c.edge_saturation);
        energy += trace;
        // Energy-weighted 1 - |sin| of the angle between edge and outline normal: linear in the
        // angle where cos^2 = en / trace would be flat (5 deg: 0.91 against 0.99).
        if (trace > 1e-12)
          normal_energy += trace * (1.0 - std::sqrt(std::max(0.0, 1.0 - en / trace)));
      }
    }
    // q2, q3 (pads), q6: colour and depth of the visible face samples; the visible faces of a box
    // tile its silhouette, so their projected areas weight the samples to pixel counts.
    for (const BoxTemplate::Face& f : t.faces) {
      double cell_area = 0;
      if (pad) {
        std::array<Eigen::Vector2d, 4> q;
        bool ok = true;
        for (std::size_t i = 0; i < 4 && ok; ++i) {
          Eigen::Vector3d p_C;
          ok = toPixel(f.corners[i], p_C, q[i]);
        }
        if (!ok) continue;
        double twice = 0;  // shoelace of the projected quadrilateral
        for (std::size_t i = 0; i < 4; ++i)
          twice += q[i].x() * q[(i + 1) % 4].y() - q[(i + 1) % 4].x() * q[i].y();
        cell_area = 0.5 * std::abs(twice) / t.grid_cells;
      }
      int n_seen = 0;
      double n_blue = 0;
      for (const Eigen::Vector3d& rel : f.samples) {
        Eigen::Vector3d p_C;
        Eigen::Vector2d uv;
        if (!toPixel(rel, p_C, uv)) continue;
        const int u = roundPx(uv.x()), v = roundPx(uv.y());
        if (!fd.inImage(u, v) || fd.hiddenByScene(u, v, p_C.z())) continue;
        if (num_occluders > 0 && hiddenByHand(rel)) continue;
        ++n_seen;
        if (pad) n_blue += fd.blueAt(uv.x(), uv.y());
        if (fd.has_depth) {
          const float z = fd.depth.at<float>(v, u);
          if (z > 0.0f && std::isfinite(z)) {
            depth_sum += std::max(0.0, 1.0 - std::abs(z - p_C.z()) / c.depth_tolerance_m);
            ++depth_n;
          }
        }
      }
      area += cell_area * n_seen;
      blue_area += cell_area * n_blue;
    }
  }
  out.pad_area_px = area;
  out.q.blue_count = std::min(1.0, blue_area / fd.blue_ref_area_px);
  out.q.blue_coverage = area > 0 ? blue_area / area : 0.0;
  out.q.edge = edge_n > 0 ? edge_sum / edge_n : 0.0;
  out.q.edge_direction = energy > 1e-12 ? normal_energy / energy : 0.0;
  out.q.depth = depth_n > 0 ? depth_sum / depth_n : 0.0;
  return out;
}

/// Weighted sum of the cues (the exponent of p(z|s) before beta).
double score(const HandTrackerConfig& c, const HandCues& q) {
  return c.weight_marker * q.marker + c.weight_blue_count * q.blue_count +
         c.weight_blue_coverage * q.blue_coverage + c.weight_edge * q.edge +
         c.weight_edge_direction * q.edge_direction + c.weight_depth * q.depth;
}

/// Weights exp(beta (s_i - max s)) with beta in [0, max_beta] chosen by bisection so that the
/// effective sample size (sum w)^2 / sum w^2 is `survival_rate` times N (Deutscher et al. 2000).
void annealingWeights(const std::vector<double>& s, double survival_rate, double max_beta,
                      std::vector<double>& w) {
  const std::size_t n = s.size();
  w.resize(n);
  const double s_max = *std::max_element(s.begin(), s.end());
  auto ess = [&](double beta) {
    double sw = 0, sw2 = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const double e = std::exp(beta * (s[i] - s_max));
      sw += e;
      sw2 += e * e;
    }
    return sw * sw / sw2;
  };
  const double target = survival_rate * static_cast<double>(n);
  double beta = max_beta;
  if (ess(max_beta) < target) {
    double lo = 0, hi = max_beta;
    for (int it = 0; it < 40; ++it) {  // 40 halvings: beta to 1e-10 of max_beta
      const double mid = 0.5 * (lo + hi);
      if (ess(mid) >= target) {
        lo = mid;
      } else {
        hi = mid;
      }
    }
    beta = lo;
  }
  double sum = 0;
  for (std::size_t i = 0; i < n; ++i) sum += w[i] = std::exp(beta * (s[i] - s_max));
  for (double& x : w) x /= sum;
}

/// Systematic resampling: one uniform draw, N evenly spaced pointers into the cumulative weights.
template <typename P>
void resample(std::vector<P>& particles, const std::vector<double>& w, Rng& rng) {
  const std::size_t n = particles.size();
  std::vector<P> out;
  out.reserve(n);
  const double step = 1.0 / static_cast<double>(n);
  double u = rng.uniform() * step, cum = w[0];
  std::size_t i = 0;
  for (std::size_t k = 0; k < n; ++k) {
    while (u > cum && i + 1 < n) cum += w[++i];
    out.push_back(particles[i]);
    u += step;
  }
  particles.swap(out);
}

/// The wrist marker found in an image.
struct MarkerDetection {
  bool found = false;
  Eigen::Vector2d px = Eigen::Vector2d::Zero();   ///< blob centroid
  Eigen::Vector3d p_C = Eigen::Vector3d::Zero();  ///< sphere centre in C
};

/// Searches the red colour class for the wrist marker within `search_m` (at the marker's depth)
/// of its predicted centre: the blob of plausible size (relative to the projected disc) and shape
/// nearest to the prediction. Its 3-D centre from the median depth of its pixels plus the depth of
/// a sphere's visible cap (the median of r sqrt(1 - rho^2) over the disc is r / sqrt(2)), or from
/// its apparent radius where depth is missing.
MarkerDetection detectMarker(const HandTrackerConfig& c, const RgbdFrame& frame,
                             const Eigen::Vector3d& predicted_C, double search_m) {
  MarkerDetection out;
  if (predicted_C.z() < kNearZ) return out;
  const CameraModel& cam = frame.camera;
  const double r = c.hand.marker_radius_m;
  const Eigen::Vector2d predicted_px = projectPoint(cam, predicted_C);
  const double radius_px = cam.fx * r / predicted_C.z();
  const double search_px = cam.fx * search_m / predicted_C.z();
  const double reach = search_px + 1.5 * radius_px;
  auto toInt = [](double x) { return static_cast<int>(std::clamp(x, -1e6, 1e6)); };
  const cv::Rect roi = cv::Rect(cv::Point(toInt(std::floor(predicted_px.x() - reach)),
                                          toInt(std::floor(predicted_px.y() - reach))),
                                cv::Point(toInt(std::ceil(predicted_px.x() + reach)) + 1,
                                          toInt(std::ceil(predicted_px.y() + reach)) + 1)) &
                       cv::Rect(0, 0, cam.width, cam.height);
  if (roi.area() <= 0) return out;
  cv::Mat classes;
  classifyColors(frame.color(roi), c, kRed, classes);
  const cv::Mat red = classes == kRed;
  cv::Mat labels, stats, centroids;
  const int num = cv::connectedComponentsWithStats(red, labels, stats, centroids, 8, CV_32S);
  const double disc_area = M_PI * radius_px * radius_px;
  int best = -1;
  double best_d = search_px;
  for (int k = 1; k < num; ++k) {
    const double area = stats.at<int>(k, cv::CC_STAT_AREA);
    const double w = stats.at<int>(k, cv::CC_STAT_WIDTH),
                 hgt = stats.at<int>(k, cv::CC_STAT_HEIGHT);
    if (area < c.marker_min_area_ratio * disc_area || area > c.marker_max_area_ratio * disc_area)
      continue;
    // A disc: its bounding box about square, filled to pi / 4 (0.4 allows the shaded crescent).
    if (w > 2.0 * hgt || hgt > 2.0 * w || area < 0.4 * w * hgt) continue;
    const Eigen::Vector2d centre(centroids.at<double>(k, 0) + roi.x,
                                 centroids.at<double>(k, 1) + roi.y);
    const double d = (centre - predicted_px).norm();
    if (d < best_d) {
      best_d = d;
      best = k;
    }
  }
  if (best < 0) return out;
  out.px =
      Eigen::Vector2d(centroids.at<double>(best, 0) + roi.x, centroids.at<double>(best, 1) + roi.y);
  const int x0 = stats.at<int>(best, cv::CC_STAT_LEFT), y0 = stats.at<int>(best, cv::CC_STAT_TOP);
  const int bw = stats.at<int>(best, cv::CC_STAT_WIDTH),
            bh = stats.at<int>(best, cv::CC_STAT_HEIGHT);
  double z = 0;
  if (!frame.depth_m.empty()) {
    std::vector<float> zs;
    for (int y = y0; y < y0 + bh; ++y) {
      const int* lp = labels.ptr<int>(y);
      const float* zp = frame.depth_m.ptr<float>(y + roi.y) + roi.x;
      for (int x = x0; x < x0 + bw; ++x)
        if (lp[x] == best && zp[x] > 0.0f && std::isfinite(zp[x])) zs.push_back(zp[x]);
    }
    // Depth on at least a third of the blob: fewer valid pixels are edge leftovers.
    if (3 * zs.size() >= static_cast<std::size_t>(stats.at<int>(best, cv::CC_STAT_AREA))) {
      std::nth_element(zs.begin(), zs.begin() + static_cast<long>(zs.size() / 2), zs.end());
      z = zs[zs.size() / 2] + r / std::sqrt(2.0);
    }
  }
  if (z <= 0) z = cam.fx * r / std::max(1.0, 0.25 * (bw + bh));
  out.found = true;
  out.p_C = cam.backProject(out.px.x(), out.px.y(), z);
  return out;
}

/// Why a frame cannot be used, or an empty string.
std::string checkFrame(const RgbdFrame& f) {
  if (std::string e = f.camera.validate(); !e.empty()) return "camera: " + e;
  std::ostringstream os;
  if (f.color.empty() || f.color.type() != CV_8UC3) {
    os << "colour image must be non-empty, 8-bit, 3 channels";
  } else if (f.color.cols != f.camera.width || f.color.rows != f.camera.height) {
    os << "colour image is " << f.color.cols << "x" << f.color.rows << " but the camera is "
       << f.camera.width << "x" << f.camera.height;
  } else if (!f.depth_m.empty() &&
             (f.depth_m.type() != CV_32FC1 || f.depth_m.size() != f.color.size())) {
    os << "depth must be empty or 32-bit float of the colour image's size";
  } else if (!f.pose_known || !finitePose(f.X_WC)) {
    os << "the camera pose X_WC is unknown or not finite";
  }
  return os.str();
}

/// Points of a cylinder's two rim circles (axis along G's z from z0 to z1, radius r) in C.
void cylinderRim(const Eigen::Isometry3d& X_CG, double z0, double z1, double r,
                 std::vector<Eigen::Vector3d>& out) {
  constexpr int kRim =
      16;  // 16 points: the polygon deviates from the circle by r (1 - cos(pi/16)) = 2 %
  out.clear();
  for (double z : {z0, z1}) {
    for (int i = 0; i < kRim; ++i) {
      const double a = 2.0 * M_PI * i / kRim;
      out.push_back(X_CG * Eigen::Vector3d(r * std::cos(a), r * std::sin(a), z));
    }
  }
}

/// Fills the convex hull of the projections of `points_C` (those in front of the near plane).
void fillProjectedHull(const CameraModel& cam, const std::vector<Eigen::Vector3d>& points_C,
                       cv::Mat& mask) {
  std::vector<cv::Point> px;
  px.reserve(points_C.size());
  constexpr double kLimit = 1e6;  // keeps far-off projections inside int range with the shift
  for (const Eigen::Vector3d& p : points_C) {
    if (p.z() < kNearZ) continue;
    const Eigen::Vector2d uv = projectPoint(cam, p);
    px.emplace_back(
        static_cast<int>(std::lround(std::clamp(uv.x(), -kLimit, kLimit) * (1 << kShift))),
        static_cast<int>(std::lround(std::clamp(uv.y(), -kLimit, kLimit) * (1 << kShift))));
  }
  if (px.size() < 3) return;
  std::vector<cv::Point> hull;
  cv::convexHull(px, hull);
  cv::fillConvexPoly(mask, hull, cv::Scalar(255), cv::LINE_8, kShift);
}

void boxCorners(const Eigen::Isometry3d& X_CG, const Eigen::Vector3d& centre_G,
                const Eigen::Vector3d& half, std::vector<Eigen::Vector3d>& out) {
  out.clear();
  for (int i = 0; i < 8; ++i)
    out.push_back(X_CG * (centre_G + Eigen::Vector3d((i & 1) ? half.x() : -half.x(),
                                                     (i & 2) ? half.y() : -half.y(),
                                                     (i & 4) ? half.z() : -half.z())));
}

/// Share of the pads' corners that project into the image (in front of the camera).
double visibleFraction(const HandModel& hand, const CameraModel& cam, const Eigen::Isometry3d& X_CG,
                       double width_m) {
  std::vector<Eigen::Vector3d> pts;
  int inside = 0;
  for (int jaw = 0; jaw < 2; ++jaw) {
    boxCorners(X_CG, hand.fingertipCenter(jaw, width_m), hand.fingertip_half_m, pts);
    for (const Eigen::Vector3d& p : pts)
      if (p.z() >= kNearZ && cam.contains(projectPoint(cam, p))) ++inside;
  }
  return inside / 16.0;
}

}  // namespace

// ---- configuration ------------------------------------------------------------------------

std::string HandModel::validate() const {
  std::ostringstream os;
  auto bad = [&](const char* field, double value, const char* constraint) {
    if (os.tellp() == 0) os << "HandModel." << field << " = " << value << " must be " << constraint;
  };
  auto positive = [&](const char* field, double v) {
    if (!(v > 0.0 && std::isfinite(v))) bad(field, v, "finite and > 0");
  };
  positive("max_width_m", max_width_m);
  static const char* const kFingertip[3] = {"fingertip_half_m.x", "fingertip_half_m.y",
                                            "fingertip_half_m.z"};
  static const char* const kFinger[3] = {"finger_half_m.x", "finger_half_m.y", "finger_half_m.z"};
  static const char* const kPalm[3] = {"palm_half_m.x", "palm_half_m.y", "palm_half_m.z"};
  for (int i = 0; i < 3; ++i) {
    positive(kFingertip[i], fingertip_half_m[i]);
    positive(kFinger[i], finger_half_m[i]);
    positive(kPalm[i], palm_half_m[i]);
  }
  positive("marker_radius_m", marker_radius_m);
  positive("wrist_radius_m", wrist_radius_m);
  positive("forearm_radius_m", forearm_radius_m);
  if (!(forearm_length_m >= 0.0 && std::isfinite(forearm_length_m)))
    bad("forearm_length_m", forearm_length_m, "finite and >= 0");
  if (!std::isfinite(fingertip_center_z_m))
    bad("fingertip_center_z_m", fingertip_center_z_m, "finite");
  if (!std::isfinite(finger_center_z_m)) bad("finger_center_z_m", finger_center_z_m, "finite");
  if (!std::isfinite(palm_center_z_m)) bad("palm_center_z_m", palm_center_z_m, "finite");
  if (!marker_p_G.allFinite()) bad("marker_p_G (norm)", marker_p_G.norm(), "finite");
  return os.str();
}

std::string HandTrackerConfig::validate() const {
  if (std::string e = hand.validate(); !e.empty()) return "HandTrackerConfig.hand: " + e;
  std::ostringstream os;
  auto bad = [&](const char* field, double value, const char* constraint) {
    if (os.tellp() == 0)
      os << "HandTrackerConfig." << field << " = " << value << " must be " << constraint;
  };
  auto positive = [&](const char* field, double v) {
    if (!(v > 0.0 && std::isfinite(v))) bad(field, v, "finite and > 0");
  };
  auto nonNegative = [&](const char* field, double v) {
    if (!(v >= 0.0 && std::isfinite(v))) bad(field, v, "finite and >= 0");
  };
  if (num_particles < 2 || num_particles > 100000)
    bad("num_particles", num_particles, "in [2, 100000]");
  if (annealing_layers < 1 || annealing_layers > 20)
    bad("annealing_layers", annealing_layers, "in [1, 20]");
  if (!(layer_noise_factor > 0.0 && layer_noise_factor <= 1.0))
    bad("layer_noise_factor", layer_noise_factor, "in (0, 1]");
  nonNegative("position_sigma_m", position_sigma_m);
  nonNegative("rotation_sigma_deg", rotation_sigma_deg);
  nonNegative("width_sigma_m", width_sigma_m);
  nonNegative("init_position_sigma_m", init_position_sigma_m);
  nonNegative("init_rotation_sigma_deg", init_rotation_sigma_deg);
  positive("max_position_offset_m", max_position_offset_m);
  if (!(max_rotation_offset_deg > 0.0 && max_rotation_offset_deg <= 90.0))
    bad("max_rotation_offset_deg", max_rotation_offset_deg, "in (0, 90]");
  nonNegative("max_width_offset_m", max_width_offset_m);
  if (!(survival_rate > 0.0 && survival_rate < 1.0))
    bad("survival_rate", survival_rate, "in (0, 1)");
  if (refine_evaluations < 0 || refine_evaluations > 10000)
    bad("refine_evaluations", refine_evaluations, "in [0, 10000]");
  positive("refine_position_step_m", refine_position_step_m);
  positive("refine_rotation_step_deg", refine_rotation_step_deg);
  if (!(offset_smoothing >= 0.0 && offset_smoothing < 1.0))
    bad("offset_smoothing", offset_smoothing, "in [0, 1)");
  if (smoothing_after_frames < 1) bad("smoothing_after_frames", smoothing_after_frames, ">= 1");
  if (!(estimate_survival_rate > 0.0 && estimate_survival_rate < 1.0))
    bad("estimate_survival_rate", estimate_survival_rate, "in (0, 1)");
  positive("max_beta", max_beta);
  nonNegative("weight_marker", weight_marker);
  nonNegative("weight_blue_count", weight_blue_count);
  nonNegative("weight_blue_coverage", weight_blue_coverage);
  nonNegative("weight_edge", weight_edge);
  nonNegative("weight_edge_direction", weight_edge_direction);
  nonNegative("weight_depth", weight_depth);
  if (os.tellp() == 0 && weight_marker + weight_blue_count + weight_blue_coverage + weight_edge +
                                 weight_edge_direction + weight_depth <=
                             0.0)
    bad("weight_marker + ... + weight_depth", 0.0, "> 0");
  positive("marker_distance_scale_m", marker_distance_scale_m);
  positive("marker_search_radius_m", marker_search_radius_m);
  if (!std::isfinite(blue_hue_deg)) bad("blue_hue_deg", blue_hue_deg, "finite");
  if (!std::isfinite(red_hue_deg)) bad("red_hue_deg", red_hue_deg, "finite");
  if (!(hue_tolerance_deg > 0.0 && hue_tolerance_deg < 90.0))
    bad("hue_tolerance_deg", hue_tolerance_deg, "in (0, 90)");
  if (!(min_saturation >= 0.0 && min_saturation < 1.0))
    bad("min_saturation", min_saturation, "in [0, 1)");
  if (!(min_value >= 0.0 && min_value < 1.0)) bad("min_value", min_value, "in [0, 1)");
  nonNegative("edge_smoothing_px", edge_smoothing_px);
  positive("edge_saturation", edge_saturation);
  positive("depth_tolerance_m", depth_tolerance_m);
  positive("occlusion_margin_m", occlusion_margin_m);
  if (outline_samples < 4 || outline_samples > 1000)
    bad("outline_samples", outline_samples, "in [4, 1000]");
  if (face_samples < 1 || face_samples > 32) bad("face_samples", face_samples, "in [1, 32]");
  if (!(marker_min_area_ratio > 0.0 && marker_min_area_ratio < marker_max_area_ratio))
    bad("marker_min_area_ratio", marker_min_area_ratio, "> 0 and < marker_max_area_ratio");
  if (!std::isfinite(marker_max_area_ratio))
    bad("marker_max_area_ratio", marker_max_area_ratio, "finite");
  if (mask_dilation_px < 0 || mask_dilation_px > 100)
    bad("mask_dilation_px", mask_dilation_px, "in [0, 100]");
  if (!(min_confidence >= 0.0 && min_confidence <= 1.0))
    bad("min_confidence", min_confidence, "in [0, 1]");
  if (!(min_visible_fraction >= 0.0 && min_visible_fraction <= 1.0))
    bad("min_visible_fraction", min_visible_fraction, "in [0, 1]");
  return os.str();
}

const char* toString(HandTrackStatus status) {
  switch (status) {
    case HandTrackStatus::kTracked:
      return "tracked";
    case HandTrackStatus::kNotInView:
      return "not in view";
    case HandTrackStatus::kLost:
      return "lost";
    case HandTrackStatus::kBadFrame:
      return "bad frame";
  }
  return "unknown";
}

// ---- mask -----------------------------------------------------------------------------------

cv::Mat drawHandMask(const HandModel& hand, const CameraModel& camera,
                     const Eigen::Isometry3d& X_CG, double width_m, int dilation_px) {
  const std::string error = camera.validate();
  NUDGE_CHECK(error.empty(), "drawHandMask: camera: ", error);
  NUDGE_CHECK(dilation_px >= 0, "drawHandMask: dilation_px = ", dilation_px, " must be >= 0");
  cv::Mat mask(camera.height, camera.width, CV_8UC1, cv::Scalar(0));
  std::vector<Eigen::Vector3d> pts;
  // Boxes: both pads and finger links, the palm.
  for (int jaw = 0; jaw < 2; ++jaw) {
    const double s = jaw == 0 ? -1.0 : 1.0;
    boxCorners(X_CG, hand.fingertipCenter(jaw, width_m), hand.fingertip_half_m, pts);
    fillProjectedHull(camera, pts, mask);
    const Eigen::Vector3d link(0.0, s * (0.5 * width_m + hand.finger_half_m.y()),
                               hand.finger_center_z_m);
    boxCorners(X_CG, link, hand.finger_half_m, pts);
    fillProjectedHull(camera, pts, mask);
  }
  boxCorners(X_CG, Eigen::Vector3d(0, 0, hand.palm_center_z_m), hand.palm_half_m, pts);
  fillProjectedHull(camera, pts, mask);
  // Wrist from the palm's back face to the marker, forearm from the marker backwards (over the
  // marker's far side and the short gap behind it).
  const double palm_back = hand.palm_center_z_m - hand.palm_half_m.z();
  const double mz = hand.marker_p_G.z();
  cylinderRim(X_CG, palm_back, mz, hand.wrist_radius_m, pts);
  fillProjectedHull(camera, pts, mask);
  if (hand.forearm_length_m > 0) {
    cylinderRim(X_CG, mz, mz - hand.marker_radius_m - 0.01 - hand.forearm_length_m,
                hand.forearm_radius_m, pts);
    fillProjectedHull(camera, pts, mask);
  }
  // Marker: the disc of the sphere's silhouette (radius f r / sqrt(d^2 - r^2)).
  const Eigen::Vector3d m_C = X_CG * hand.marker_p_G;
  const double r = hand.marker_radius_m;
  if (m_C.z() > kNearZ + r && m_C.norm() > r) {
    const Eigen::Vector2d uv = projectPoint(camera, m_C);
    const double rho = camera.fx * r / std::sqrt(m_C.squaredNorm() - r * r);
    if (std::abs(uv.x()) < 1e6 && std::abs(uv.y()) < 1e6) {
      cv::circle(mask,
                 cv::Point(static_cast<int>(std::lround(uv.x() * (1 << kShift))),
                           static_cast<int>(std::lround(uv.y() * (1 << kShift)))),
                 static_cast<int>(std::lround(rho * (1 << kShift))), cv::Scalar(255), cv::FILLED,
                 cv::LINE_8, kShift);
    }
  }
  if (dilation_px > 0) {
    const cv::Rect box = cv::boundingRect(mask);
    if (box.area() > 0) {
      const cv::Rect grown(box.x - dilation_px, box.y - dilation_px, box.width + 2 * dilation_px,
                           box.height + 2 * dilation_px);
      const cv::Rect region = grown & cv::Rect(0, 0, mask.cols, mask.rows);
      cv::Mat dilated;
      const cv::Mat kernel = cv::getStructuringElement(
          cv::MORPH_ELLIPSE, cv::Size(2 * dilation_px + 1, 2 * dilation_px + 1));
      cv::dilate(mask(region), dilated, kernel);
      dilated.copyTo(mask(region));
    }
  }
  return mask;
}

HandCues rateHandConfiguration(const HandTrackerConfig& config, const RgbdFrame& frame,
                               const Eigen::Isometry3d& X_WG, double width_m) {
  const std::string config_error = config.validate();
  NUDGE_CHECK(config_error.empty(), "rateHandConfiguration: ", config_error);
  const std::string error = checkFrame(frame);
  NUDGE_CHECK(error.empty(), "rateHandConfiguration: ", error);
  NUDGE_CHECK(finitePose(X_WG) && std::isfinite(width_m) && width_m >= 0.0,
              "rateHandConfiguration: the hand pose or width_m = ", width_m, " is not finite");
  FrameData fd;
  fd.camera = frame.camera;
  fd.occlusion_margin_m = config.occlusion_margin_m;
  fd.roi = cv::Rect(0, 0, frame.camera.width, frame.camera.height);
  classifyColors(frame.color, config, kBlue, fd.classes);
  cv::Mat gx, gy;
  colorTensor(frame.color, config.edge_smoothing_px, gx, gy, fd.tensor);
  fd.depth = frame.depth_m;
  fd.has_depth = !fd.depth.empty();
  const Eigen::Isometry3d X_CG = frame.X_WC.inverse() * X_WG;
  const MarkerDetection marker = detectMarker(config, frame, X_CG * config.hand.marker_p_G, 0.10);
  fd.marker_found = marker.found;
  fd.marker_C = marker.p_C;
  fd.marker_px = marker.px;
  const std::vector<BoxTemplate> tpl = buildTemplates(config, frame.camera, X_CG, width_m);
  fd.blue_ref_area_px = std::max(1.0, rate(config, fd, tpl, X_CG, width_m).pad_area_px);
  return rate(config, fd, tpl, X_CG, width_m).q;
}

// ---- tracker --------------------------------------------------------------------------------

HandTracker::HandTracker(const HandTrackerConfig& config) : config_(config), rng_(config.seed) {
  const std::string error = config_.validate();
  NUDGE_CHECK(error.empty(), "HandTracker: ", error);
}

void HandTracker::perturb(Particle& p, const Eigen::Vector3d& nu, const Eigen::Vector3d& omega,
                          double dw) const {
  const Eigen::Vector3d& m = config_.hand.marker_p_G;
  const Eigen::Matrix3d R_old = expRotation(p.r);
  Eigen::Vector3d r_new = logRotation(R_old * expRotation(omega));
  const double max_rot = config_.max_rotation_offset_deg * kDegToRad;
  if (r_new.norm() > max_rot) r_new *= max_rot / r_new.norm();
  // Turn about the marker: the marker, at dt + R m in Gb, stays where it was.
  p.dt_Gb += (R_old - expRotation(r_new)) * m + nu;
  p.r = r_new;
  const double max_t = config_.max_position_offset_m;
  for (int i = 0; i < 3; ++i) p.dt_Gb[i] = std::clamp(p.dt_Gb[i], -max_t, max_t);
  p.dw = std::clamp(p.dw + dw, -config_.max_width_offset_m, config_.max_width_offset_m);
}

void HandTracker::reset(const Eigen::Isometry3d& X_WG_believed, double width_m) {
  NUDGE_CHECK(finitePose(X_WG_believed),
              "HandTracker::reset: the believed hand pose is not finite");
  NUDGE_CHECK(std::isfinite(width_m) && width_m >= 0.0, "HandTracker::reset: width_m = ", width_m,
              " must be finite and >= 0");
  rng_ = Rng(config_.seed);
  particles_.assign(static_cast<std::size_t>(config_.num_particles), Particle{});
  const double sp = config_.init_position_sigma_m;
  const double sr = config_.init_rotation_sigma_deg * kDegToRad;
  for (Particle& p : particles_) {
    const Eigen::Vector3d nu(sp * rng_.normal(), sp * rng_.normal(), sp * rng_.normal());
    const Eigen::Vector3d omega(sr * rng_.normal(), sr * rng_.normal(), sr * rng_.normal());
    perturb(p, nu, omega, config_.width_sigma_m * rng_.normal());
  }
  mean_ = Particle{};
  initialized_ = true;
  needs_marker_correction_ = true;
  frames_tracked_ = 0;
}

HandTrackResult HandTracker::update(const RgbdFrame& frame, const Eigen::Isometry3d& X_WG_believed,
                                    double width_m) {
  NUDGE_CHECK(finitePose(X_WG_believed),
              "HandTracker::update: the believed hand pose is not finite");
  NUDGE_CHECK(std::isfinite(width_m) && width_m >= 0.0, "HandTracker::update: width_m = ", width_m,
              " must be finite and >= 0");
  const HandTrackerConfig& c = config_;
  const HandModel& hand = c.hand;
  HandTrackResult result;
  if (!initialized_) reset(X_WG_believed, width_m);

  // The offset X_GbG and the jaw width of a particle.
  auto poseOf = [&](const Particle& p) {
    Eigen::Isometry3d X_GbG = Eigen::Isometry3d::Identity();
    X_GbG.linear() = expRotation(p.r);
    X_GbG.translation() = p.dt_Gb;
    return X_GbG;
  };
  auto widthOf = [&](const Particle& p) {
    return std::clamp(width_m + p.dw, 0.0, hand.max_width_m);
  };
  // Fills the result's pose fields from an offset (also for the prediction when not tracked).
  auto describe = [&](const Particle& p, const CameraModel* cam, const Eigen::Isometry3d* X_CW) {
    result.X_GbG = poseOf(p);
    result.X_WG = X_WG_believed * result.X_GbG;
    result.width_m = widthOf(p);
    for (int jaw = 0; jaw < 2; ++jaw) {
      const std::size_t j = static_cast<std::size_t>(jaw);
      result.fingertip_W[j] = result.X_WG * hand.fingertipCenter(jaw, result.width_m);
      if (cam != nullptr) {
        const Eigen::Vector3d p_C = *X_CW * result.fingertip_W[j];
        result.fingertip_in_image[j] = p_C.z() >= kNearZ && cam->contains(projectPoint(*cam, p_C));
        if (p_C.z() >= kNearZ) result.fingertip_px[j] = projectPoint(*cam, p_C);
      }
    }
    if (cam != nullptr)
      result.hand_mask =
          drawHandMask(hand, *cam, *X_CW * result.X_WG, result.width_m, c.mask_dilation_px);
  };

  // Stage 0: a frame the tracker cannot read leaves the state as it is.
  if (const std::string error = checkFrame(frame); !error.empty()) {
    describe(mean_, nullptr, nullptr);
    result.status = HandTrackStatus::kBadFrame;
    result.message = "bad frame: " + error;
    return result;
  }
  const CameraModel& cam = frame.camera;
  const Eigen::Isometry3d X_CW = frame.X_WC.inverse();
  const Eigen::Isometry3d X_CGb = X_CW * X_WG_believed;

  // Stage 1: is the predicted hand in view at all?
  const Eigen::Isometry3d X_CG_prior = X_CGb * poseOf(mean_);
  if (visibleFraction(hand, cam, X_CG_prior, widthOf(mean_)) < c.min_visible_fraction) {
    describe(mean_, &cam, &X_CW);
    result.status = HandTrackStatus::kNotInView;
    frames_tracked_ = 0;
    result.message = "the predicted fingertips project outside the image";
    return result;
  }

  // Stage 2: the wrist marker near its predicted place (on a first frame anywhere in the interval
  // around proprioception); on the first frame it corrects the particles' position (§5.1.1: "the
  // particles are initialized with the position from the localization of the spherical marker").
  FrameData fd;
  fd.camera = cam;
  fd.depth = frame.depth_m;
  fd.has_depth = !fd.depth.empty();
  fd.occlusion_margin_m = c.occlusion_margin_m;
  const Eigen::Vector3d marker_prior_C = X_CG_prior * hand.marker_p_G;
  const double search_m = needs_marker_correction_
                              ? std::sqrt(3.0) * c.max_position_offset_m +
                                    c.max_rotation_offset_deg * kDegToRad * hand.marker_p_G.norm()
                              : c.marker_search_radius_m;
  const MarkerDetection marker = detectMarker(c, frame, marker_prior_C, search_m);
  fd.marker_found = marker.found;
  fd.marker_C = marker.p_C;
  fd.marker_px = marker.px;
  if (needs_marker_correction_ && marker.found) {
    const Eigen::Vector3d shift_Gb = X_CGb.linear().transpose() * (marker.p_C - marker_prior_C);
    for (Particle& p : particles_) perturb(p, shift_Gb, Eigen::Vector3d::Zero(), 0.0);
    mean_.dt_Gb += shift_Gb;
    needs_marker_correction_ = false;
  }

  // Stage 3: the first layer's noise, then colour classes and edges once per frame in the region
  // that all particles' pads project into, with a margin for the later layers' noise (two
  // sigmas of translation plus rotation about the marker, 0.25 m from the pads).
  std::vector<double> scores(particles_.size()), weights;
  auto noiseLayer = [&](int layer) {
    const double f = std::pow(c.layer_noise_factor, layer);
    const double sp = f * c.position_sigma_m, sr = f * c.rotation_sigma_deg * kDegToRad;
    const double sw = f * c.width_sigma_m;
    for (Particle& p : particles_) {
      const Eigen::Vector3d nu(sp * rng_.normal(), sp * rng_.normal(), sp * rng_.normal());
      const Eigen::Vector3d omega(sr * rng_.normal(), sr * rng_.normal(), sr * rng_.normal());
      perturb(p, nu, omega, sw * rng_.normal());
    }
  };
  noiseLayer(0);
  double u0 = std::numeric_limits<double>::infinity(), v0 = u0, u1 = -u0, v1 = -u0;
  double z_min = std::numeric_limits<double>::infinity();
  const double pad_radius = hand.fingertip_half_m.norm();
  for (const Particle& p : particles_) {
    const Eigen::Isometry3d X_CG = X_CGb * poseOf(p);
    for (int jaw = 0; jaw < 2; ++jaw) {
      const Eigen::Vector3d p_C = X_CG * hand.fingertipCenter(jaw, widthOf(p));
      if (p_C.z() < kNearZ) continue;
      const Eigen::Vector2d uv = projectPoint(cam, p_C);
      const double rpx = cam.fx * pad_radius / p_C.z();
      u0 = std::min(u0, uv.x() - rpx);
      u1 = std::max(u1, uv.x() + rpx);
      v0 = std::min(v0, uv.y() - rpx);
      v1 = std::max(v1, uv.y() + rpx);
      z_min = std::min(z_min, p_C.z());
    }
  }
  double later_noise = 0;  // sum of the later layers' noise factors
  for (int layer = 1; layer < c.annealing_layers; ++layer)
    later_noise += std::pow(c.layer_noise_factor, layer);
  const double margin_m =
      2.0 * later_noise * (c.position_sigma_m + c.rotation_sigma_deg * kDegToRad * 0.25);
  const double margin_px =
      cam.fx * margin_m / std::max(z_min, kNearZ) + 3.0 * c.edge_smoothing_px + 2.0;
  auto toInt = [](double x) { return static_cast<int>(std::clamp(x, -1e6, 1e6)); };
  const cv::Rect roi =
      cv::Rect(
          cv::Point(toInt(std::floor(u0 - margin_px)), toInt(std::floor(v0 - margin_px))),
          cv::Point(toInt(std::ceil(u1 + margin_px)) + 1, toInt(std::ceil(v1 + margin_px)) + 1)) &
      cv::Rect(0, 0, cam.width, cam.height);
  fd.roi = roi.area() > 0 ? roi : cv::Rect(0, 0, 1, 1);
  const cv::Mat bgr_roi = frame.color(fd.roi);
  classifyColors(bgr_roi, c, kBlue, classes_);
  colorTensor(bgr_roi, c.edge_smoothing_px, gx_, gy_, tensor_);
  fd.classes = classes_;
  fd.tensor = tensor_;

  // Stage 4: the pads' visible model points at the prior, and q2's reference area there.
  const Eigen::Isometry3d X_CG_ref = X_CGb * poseOf(mean_);
  const std::vector<BoxTemplate> tpl = buildTemplates(c, cam, X_CG_ref, widthOf(mean_));
  fd.blue_ref_area_px = std::max(1.0, rate(c, fd, tpl, X_CG_ref, widthOf(mean_)).pad_area_px);

  // Stage 5: annealing layers (§5.1.1; Deutscher et al. 2000): rate, weight, resample, shrink.
  for (int layer = 0; layer < c.annealing_layers; ++layer) {
    if (layer > 0) {
      resample(particles_, weights, rng_);
      noiseLayer(layer);
    }
    for (std::size_t i = 0; i < particles_.size(); ++i)
      scores[i] =
          score(c, rate(c, fd, tpl, X_CGb * poseOf(particles_[i]), widthOf(particles_[i])).q);
    annealingWeights(scores, c.survival_rate, c.max_beta, weights);
  }

  // Stage 6: the estimate is the probability-weighted mean of the last layer's particles, at the
  // sharper estimate_survival_rate.
  std::vector<double> est_weights;
  annealingWeights(scores, c.estimate_survival_rate, c.max_beta, est_weights);
  Particle est;
  est.dt_Gb.setZero();
  est.r.setZero();
  est.dw = 0;
  for (std::size_t i = 0; i < particles_.size(); ++i) {
    est.dt_Gb += est_weights[i] * particles_[i].dt_Gb;
    est.r += est_weights[i] * particles_[i].r;
    est.dw += est_weights[i] * particles_[i].dw;
  }
  // Stage 6b: polish the estimate by a pattern search on the same rating (Hooke and Jeeves 1961's
  // exploratory moves): each of the 7 offsets by +-step (turns about the marker, as the noise),
  // keep what rates higher, halve the steps when nothing does. The particles find the peak's
  // neighbourhood; 150 of them in 7 dimensions rarely sit on its top.
  auto scoreOf = [&](const Particle& p) {
    return score(c, rate(c, fd, tpl, X_CGb * poseOf(p), widthOf(p)).q);
  };
  if (c.refine_evaluations > 0) {
    double best = scoreOf(est);
    double step_t = c.refine_position_step_m, step_r = c.refine_rotation_step_deg * kDegToRad;
    double step_w = 0.5 * c.refine_position_step_m;
    int evaluations = 1;
    while (evaluations < c.refine_evaluations && step_t > 0.05 * c.refine_position_step_m) {
      bool improved = false;
      for (int dof = 0; dof < 7 && evaluations < c.refine_evaluations; ++dof) {
        for (double sign : {1.0, -1.0}) {
          Particle q = est;
          Eigen::Vector3d nu = Eigen::Vector3d::Zero(), omega = Eigen::Vector3d::Zero();
          double dw = 0;
          if (dof < 3) {
            nu[dof] = sign * step_t;
          } else if (dof < 6) {
            omega[dof - 3] = sign * step_r;
          } else {
            dw = sign * step_w;
          }
          perturb(q, nu, omega, dw);
          const double sq = scoreOf(q);
          ++evaluations;
          if (sq > best) {
            best = sq;
            est = q;
            improved = true;
            break;
          }
        }
      }
      if (!improved) {
        step_t *= 0.5;
        step_r *= 0.5;
        step_w *= 0.5;
      }
    }
  }
  double var_t = 0, var_r = 0;
  const Eigen::Isometry3d X_GbG_est = poseOf(est);
  for (std::size_t i = 0; i < particles_.size(); ++i) {
    const Eigen::Isometry3d X = poseOf(particles_[i]);
    var_t += weights[i] * (X.translation() - X_GbG_est.translation()).squaredNorm();
    var_r += weights[i] * std::pow(rotationAngle(X.linear().transpose() * X_GbG_est.linear()), 2);
  }
  result.position_spread_m = std::sqrt(var_t);
  result.rotation_spread_deg = std::sqrt(var_r) / kDegToRad;

  // Stage 7: the cues at the estimate decide between tracked and lost.
  const Rating at_est = rate(c, fd, tpl, X_CGb * X_GbG_est, widthOf(est));
  result.cues = at_est.q;
  double weight_sum =
      c.weight_blue_count + c.weight_blue_coverage + c.weight_edge + c.weight_edge_direction;
  if (fd.marker_found) weight_sum += c.weight_marker;
  if (!frame.depth_m.empty()) weight_sum += c.weight_depth;
  result.confidence = weight_sum > 0 ? std::clamp(score(c, at_est.q) / weight_sum, 0.0, 1.0) : 0.0;
  result.marker_detected = fd.marker_found;
  if (fd.marker_found) {
    result.marker_px = fd.marker_px;
    result.marker_W = frame.X_WC * fd.marker_C;
  }
  std::ostringstream msg;
  msg.precision(3);
  if (result.confidence < c.min_confidence) {
    describe(mean_, &cam, &X_CW);
    result.status = HandTrackStatus::kLost;
    msg << "lost: confidence " << result.confidence << " < " << c.min_confidence << " (marker "
        << (fd.marker_found ? "found" : "not found") << ", blue coverage " << at_est.q.blue_coverage
        << ", edges " << at_est.q.edge << "); restarting next frame";
    initialized_ = false;
    frames_tracked_ = 0;
  } else {
    // Temporal smoothing of the offset (the calibration error changes slowly; the frame's
    // estimate jitters with the image noise): an exponential moving average.
    if (c.offset_smoothing > 0.0 && frames_tracked_ >= c.smoothing_after_frames) {
      const double a = 1.0 - c.offset_smoothing;
      Particle smooth;
      smooth.dt_Gb = mean_.dt_Gb + a * (est.dt_Gb - mean_.dt_Gb);
      smooth.r = logRotation(
          expRotation(mean_.r) *
          expRotation(a * logRotation(expRotation(mean_.r).transpose() * expRotation(est.r))));
      smooth.dw = mean_.dw + a * (est.dw - mean_.dw);
      est = smooth;
    }
    mean_ = est;
    describe(mean_, &cam, &X_CW);
    result.status = HandTrackStatus::kTracked;
    ++frames_tracked_;
    resample(particles_, weights, rng_);
    // The polished estimate joins the next frame's particles (in place of one drawn at random:
    // after resampling they are all alike).
    if (c.refine_evaluations > 0) particles_[rng_.index(particles_.size())] = est;
    msg << "tracked: confidence " << result.confidence << ", offset "
        << 1000.0 * result.X_GbG.translation().norm() << " mm / "
        << rotationAngle(result.X_GbG.linear()) / kDegToRad << " deg from proprioception, marker "
        << (fd.marker_found ? "found" : "not found");
  }
  result.frames_tracked = frames_tracked_;
  result.message = msg.str();
  return result;
}

}  // namespace nudge::collision
