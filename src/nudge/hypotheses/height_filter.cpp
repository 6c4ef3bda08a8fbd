#include "nudge/hypotheses/height_filter.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <sstream>
#include <utility>

#include "nudge/core/check.hpp"
#include "nudge/core/rng.hpp"
#include "nudge/geometry/primitives.hpp"

namespace nudge {

namespace {

constexpr double kReferenceWidth = 640.0;
constexpr double kDegToRad = 3.14159265358979323846 / 180.0;
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

/// The sampled depth points of a frame in W with their grid cell.
struct Samples {
  std::vector<Eigen::Vector3f> points_W;
  std::vector<cv::Point> cells;  ///< grid cell (col, row); pixel = cell * stride
  int stride = 1;
  cv::Size grid;
};

bool usableDepth(float z, const HeightFilterConfig& config) {
  return std::isfinite(z) && z >= config.min_depth_m && z <= config.max_depth_m;
}

Samples samplePoints(const RgbdFrame& frame, int stride, const HeightFilterConfig& config) {
  Samples s;
  s.stride = stride;
  s.grid = cv::Size((frame.depth_m.cols + stride - 1) / stride,
                    (frame.depth_m.rows + stride - 1) / stride);
  const Eigen::Isometry3f X_WC = frame.X_WC.cast<float>();
  for (int row = 0; row < s.grid.height; ++row) {
    const int v = row * stride;
    const float* z_row = frame.depth_m.ptr<float>(v);
    for (int col = 0; col < s.grid.width; ++col) {
      const int u = col * stride;
      const float z = z_row[u];
      if (!usableDepth(z, config)) continue;
      s.points_W.push_back(X_WC * frame.camera.backProject(u, v, z).cast<float>());
      s.cells.emplace_back(col, row);
    }
  }
  return s;
}

/// A plane of the sequential RANSAC with its inliers (indices into Samples).
struct PlaneCandidate {
  Plane plane;
  std::vector<int> inliers;
};

/// Orients the plane so that the camera origin o_W is on its positive side.
Plane orientTowards(Plane plane, const Eigen::Vector3d& o_W) {
  if (plane.signedDistance(o_W) < 0.0) {
    plane.normal = -plane.normal;
    plane.d = -plane.d;
  }
  return plane;
}

/// Sequential RANSAC: up to max_planes planes, each holding >= min_points of the points still
/// unexplained, the inliers of each removed before the next is searched.
std::vector<PlaneCandidate> extractPlanes(const Samples& samples, const Eigen::Vector3d& o_W,
                                          std::size_t min_points,
                                          const HeightFilterConfig& config) {
  std::vector<PlaneCandidate> planes;
  std::vector<int> remaining(samples.points_W.size());
  for (std::size_t i = 0; i < remaining.size(); ++i) remaining[i] = static_cast<int>(i);
  Rng rng(config.seed);
  const double thr = config.plane_inlier_distance_m;
  for (int k = 0; k < config.max_planes && remaining.size() >= std::max<std::size_t>(min_points, 3);
       ++k) {
    // Score hypotheses on an evenly strided subset of the remaining points.
    const std::size_t step = std::max<std::size_t>(
        1, remaining.size() / static_cast<std::size_t>(config.ransac_score_points));
    std::vector<Eigen::Vector3f> score_pts;
    score_pts.reserve(remaining.size() / step + 1);
    for (std::size_t i = 0; i < remaining.size(); i += step)
      score_pts.push_back(samples.points_W[static_cast<std::size_t>(remaining[i])]);

    std::optional<Plane> best;
    std::size_t best_count = 0;
    for (int it = 0; it < config.ransac_iterations; ++it) {
      // Three draws in a fixed order (argument evaluation order is unspecified).
      const auto pick = [&] {
        return samples.points_W[static_cast<std::size_t>(remaining[rng.index(remaining.size())])]
            .cast<double>();
      };
      const Eigen::Vector3d p1 = pick();
      const Eigen::Vector3d p2 = pick();
      const Eigen::Vector3d p3 = pick();
      const std::optional<Plane> plane = planeFromPoints(p1, p2, p3);
      if (!plane) continue;
      std::size_t count = 0;
      const Eigen::Vector3f n = plane->normal.cast<float>();
      const float d = static_cast<float>(plane->d);
      for (const Eigen::Vector3f& p : score_pts) count += std::abs(n.dot(p) + d) < thr ? 1 : 0;
      if (count > best_count) {
        best_count = count;
        best = plane;
      }
    }
    if (!best) break;

    // Refit on all inliers among the remaining points (least squares), then collect them again.
    const auto collect = [&](const Plane& plane, std::vector<int>& in, std::vector<int>* out) {
      in.clear();
      if (out != nullptr) out->clear();
      const Eigen::Vector3f n = plane.normal.cast<float>();
      const float d = static_cast<float>(plane.d);
      for (int i : remaining) {
        if (std::abs(n.dot(samples.points_W[static_cast<std::size_t>(i)]) + d) < thr) {
          in.push_back(i);
        } else if (out != nullptr) {
          out->push_back(i);
        }
      }
    };
    std::vector<int> inliers, outliers;
    collect(*best, inliers, nullptr);
    std::vector<Eigen::Vector3f> inlier_pts;
    inlier_pts.reserve(inliers.size());
    for (int i : inliers) inlier_pts.push_back(samples.points_W[static_cast<std::size_t>(i)]);
    Plane plane = *best;
    if (const std::optional<Plane> refit = fitPlaneLeastSquares(inlier_pts)) plane = *refit;
    plane = orientTowards(plane, o_W);
    collect(plane, inliers, &outliers);
    if (inliers.size() < min_points) break;
    planes.push_back({plane, std::move(inliers)});
    remaining = std::move(outliers);
  }
  return planes;
}

double angleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) / kDegToRad;
}

/// §3.1.4 local height at one scale: per bin (mean height - mean height of the 8 neighbour bins),
/// added to `local` at every pixel of the bin; `defined` marks pixels that got a value.
void addLocalHeightAtScale(const cv::Mat& height, const cv::Mat& context, int bin, double min_fill,
                           cv::Mat& local, cv::Mat& defined) {
  const int gw = (height.cols + bin - 1) / bin;
  const int gh = (height.rows + bin - 1) / bin;
  cv::Mat sum(gh, gw, CV_64FC1, cv::Scalar(0.0));
  cv::Mat cnt(gh, gw, CV_64FC1, cv::Scalar(0.0));
  for (int y = 0; y < height.rows; ++y) {
    const float* h = height.ptr<float>(y);
    const unsigned char* c = context.ptr<unsigned char>(y);
    double* srow = sum.ptr<double>(y / bin);
    double* crow = cnt.ptr<double>(y / bin);
    for (int x = 0; x < height.cols; ++x) {
      if (c[x] == 0) continue;
      srow[x / bin] += h[x];
      crow[x / bin] += 1.0;
    }
  }
  // Bins with too few usable pixels take no part, neither as centre nor as neighbour.
  const double min_count = std::max(1.0, min_fill * bin * bin);
  for (int r = 0; r < gh; ++r) {
    for (int q = 0; q < gw; ++q) {
      if (cnt.at<double>(r, q) < min_count) {
        cnt.at<double>(r, q) = 0.0;
        sum.at<double>(r, q) = 0.0;
      }
    }
  }
  // Sums over the 3x3 neighbourhood (zero outside the image) minus the centre: the 8 neighbours,
  // their mean weighted by point count (= the mean of all their points).
  cv::Mat sum9, cnt9;
  cv::boxFilter(sum, sum9, -1, cv::Size(3, 3), cv::Point(-1, -1), false, cv::BORDER_CONSTANT);
  cv::boxFilter(cnt, cnt9, -1, cv::Size(3, 3), cv::Point(-1, -1), false, cv::BORDER_CONSTANT);
  cv::Mat diff(gh, gw, CV_32FC1, cv::Scalar(kNaN));
  for (int r = 0; r < gh; ++r) {
    for (int q = 0; q < gw; ++q) {
      const double c = cnt.at<double>(r, q);
      const double cn = cnt9.at<double>(r, q) - c;
      if (c <= 0.0 || cn < 0.5) continue;
      const double mean = sum.at<double>(r, q) / c;
      const double mean_nb = (sum9.at<double>(r, q) - sum.at<double>(r, q)) / cn;
      diff.at<float>(r, q) = static_cast<float>(mean - mean_nb);
    }
  }
  for (int y = 0; y < height.rows; ++y) {
    const float* drow = diff.ptr<float>(y / bin);
    float* l = local.ptr<float>(y);
    unsigned char* def = defined.ptr<unsigned char>(y);
    for (int x = 0; x < height.cols; ++x) {
      const float v = drow[x / bin];
      if (std::isnan(v)) continue;
      l[x] += v;
      def[x] = 255;
    }
  }
}

/// The support plane of a validated frame (file comment of computeHeightMap()), with the samples
/// and inliers the height map goes on from; `failure` says why there is none.
struct SupportFit {
  Samples samples;
  PlaneCandidate support;
  std::string failure;  ///< empty if a support was found
};

SupportFit fitSupport(const RgbdFrame& frame, const HeightFilterConfig& config) {
  SupportFit out;
  const double width_scale = frame.depth_m.cols / kReferenceWidth;
  const Eigen::Vector3d o_W = frame.X_WC.translation();

  // Support plane: sequential RANSAC on the sampled back-projected depth.
  const int stride =
      std::max(1, static_cast<int>(std::lround(config.sample_stride_px * width_scale)));
  out.samples = samplePoints(frame, stride, config);
  const Samples& samples = out.samples;
  constexpr std::size_t kMinPoints = 30;  // below this a plane fit is not meaningful
  if (samples.points_W.size() < kMinPoints) {
    std::ostringstream os;
    os << "only " << samples.points_W.size() << " sampled pixels have a depth in ["
       << config.min_depth_m << ", " << config.max_depth_m
       << "] m; the support plane needs at least " << kMinPoints;
    out.failure = os.str();
    return out;
  }
  const auto min_points = static_cast<std::size_t>(std::max(
      3.0, std::ceil(config.min_plane_fraction * static_cast<double>(samples.points_W.size()))));
  std::vector<PlaneCandidate> planes = extractPlanes(samples, o_W, min_points, config);
  if (planes.empty()) {
    std::ostringstream os;
    os << "no plane holds " << config.min_plane_fraction * 100.0 << " % of the "
       << samples.points_W.size()
       << " sampled depth points (plane_inlier_distance_m = " << config.plane_inlier_distance_m
       << ")";
    out.failure = os.str();
    return out;
  }
  // Choose the support: planes whose normal agrees with the up prior (z_W with a pose, the
  // image's up -y_C without); of those parallel to the largest, the nearest to the camera.
  const Eigen::Vector3d up_W =
      frame.pose_known ? Eigen::Vector3d::UnitZ()
                       : Eigen::Vector3d(frame.X_WC.linear() * -Eigen::Vector3d::UnitY());
  const double max_tilt = frame.pose_known ? config.max_support_tilt_known_pose_deg
                                           : config.max_support_tilt_unknown_pose_deg;
  std::vector<std::size_t> qualifying;
  for (std::size_t i = 0; i < planes.size(); ++i) {
    if (angleDeg(planes[i].plane.normal, up_W) <= max_tilt) qualifying.push_back(i);
  }
  std::size_t chosen = 0;  // fallback: the largest plane (planes come out largest first, roughly)
  for (std::size_t i = 1; i < planes.size(); ++i) {
    if (planes[i].inliers.size() > planes[chosen].inliers.size()) chosen = i;
  }
  if (!qualifying.empty()) {
    std::size_t reference = qualifying.front();
    for (std::size_t i : qualifying) {
      if (planes[i].inliers.size() > planes[reference].inliers.size()) reference = i;
    }
    chosen = reference;
    for (std::size_t i : qualifying) {
      if (angleDeg(planes[i].plane.normal, planes[reference].plane.normal) >
          config.max_parallel_deg)
        continue;
      if (planes[i].plane.signedDistance(o_W) < planes[chosen].plane.signedDistance(o_W))
        chosen = i;
    }
  }
  out.support = std::move(planes[chosen]);
  return out;
}

}  // namespace

SupportPlaneFit frameSupportPlane(const RgbdFrame& frame, const HeightFilterConfig& config) {
  if (std::string e = config.validate(); !e.empty()) NUDGE_FAIL("HeightFilterConfig: ", e);
  if (std::string e = frame.validate(); !e.empty())
    NUDGE_FAIL("frameSupportPlane: invalid frame: ", e);
  const SupportFit fit = fitSupport(frame, config);
  SupportPlaneFit out;
  out.failure = fit.failure;
  if (!fit.failure.empty()) return out;
  out.plane_W << fit.support.plane.normal, fit.support.plane.d;
  out.fraction = static_cast<double>(fit.support.inliers.size()) /
                 static_cast<double>(fit.samples.points_W.size());
  out.valid = true;
  return out;
}

std::string HeightFilterConfig::validate() const {
  std::ostringstream os;
  if (!(min_depth_m >= 0.0)) {
    os << "min_depth_m = " << min_depth_m << " must be >= 0";
  } else if (!(max_depth_m > min_depth_m)) {
    os << "max_depth_m = " << max_depth_m << " must be > min_depth_m = " << min_depth_m;
  } else if (sample_stride_px < 1) {
    os << "sample_stride_px = " << sample_stride_px << " must be >= 1";
  } else if (ransac_iterations < 1) {
    os << "ransac_iterations = " << ransac_iterations << " must be >= 1";
  } else if (ransac_score_points < 3) {
    os << "ransac_score_points = " << ransac_score_points << " must be >= 3";
  } else if (!(plane_inlier_distance_m > 0.0)) {
    os << "plane_inlier_distance_m = " << plane_inlier_distance_m << " must be > 0";
  } else if (max_planes < 1) {
    os << "max_planes = " << max_planes << " must be >= 1";
  } else if (!(min_plane_fraction > 0.0 && min_plane_fraction <= 1.0)) {
    os << "min_plane_fraction = " << min_plane_fraction << " must be in (0, 1]";
  } else if (!(max_support_tilt_known_pose_deg >= 0.0 && max_support_tilt_known_pose_deg <= 90.0)) {
    os << "max_support_tilt_known_pose_deg = " << max_support_tilt_known_pose_deg
       << " must be in [0, 90]";
  } else if (!(max_support_tilt_unknown_pose_deg >= 0.0 &&
               max_support_tilt_unknown_pose_deg <= 180.0)) {
    os << "max_support_tilt_unknown_pose_deg = " << max_support_tilt_unknown_pose_deg
       << " must be in [0, 180]";
  } else if (!(max_parallel_deg >= 0.0 && max_parallel_deg <= 90.0)) {
    os << "max_parallel_deg = " << max_parallel_deg << " must be in [0, 90]";
  } else if (!(max_height_m > 0.0)) {
    os << "max_height_m = " << max_height_m << " must be > 0";
  } else if (!(min_height_m < 0.0)) {
    os << "min_height_m = " << min_height_m << " must be < 0 (the support itself has height ~0)";
  } else if (bin_sizes_px.empty()) {
    os << "bin_sizes_px is empty; it needs at least one bin size";
  } else if (std::any_of(bin_sizes_px.begin(), bin_sizes_px.end(), [](int b) { return b < 1; })) {
    os << "bin_sizes_px holds " << *std::min_element(bin_sizes_px.begin(), bin_sizes_px.end())
       << "; every bin size must be >= 1";
  } else if (!(min_bin_fill > 0.0 && min_bin_fill <= 1.0)) {
    os << "min_bin_fill = " << min_bin_fill << " must be in (0, 1]";
  } else if (!std::isfinite(min_local_height_m)) {
    os << "min_local_height_m = " << min_local_height_m << " must be finite";
  } else if (!std::isfinite(min_height_above_support_m)) {
    os << "min_height_above_support_m = " << min_height_above_support_m << " must be finite";
  } else if (!(min_valid_fraction >= 0.0 && min_valid_fraction <= 1.0)) {
    os << "min_valid_fraction = " << min_valid_fraction << " must be in [0, 1]";
  } else if (!(min_context_fraction >= 0.0 && min_context_fraction <= 1.0)) {
    os << "min_context_fraction = " << min_context_fraction << " must be in [0, 1]";
  }
  return os.str();
}

HeightMap computeHeightMap(const RgbdFrame& frame, const HeightFilterConfig& config) {
  if (std::string e = config.validate(); !e.empty()) NUDGE_FAIL("HeightFilterConfig: ", e);
  if (std::string e = frame.validate(); !e.empty())
    NUDGE_FAIL("computeHeightMap: invalid frame: ", e);

  HeightMap out;
  const cv::Size size = frame.depth_m.size();
  const double width_scale = size.width / kReferenceWidth;
  const SupportFit fit = fitSupport(frame, config);
  if (!fit.failure.empty()) {
    out.failure = fit.failure;
    return out;
  }
  const Samples& samples = fit.samples;
  const int stride = samples.stride;
  const Plane support = fit.support.plane;
  out.support_plane_W << support.normal, support.d;
  out.support_fraction = static_cast<double>(fit.support.inliers.size()) /
                         static_cast<double>(samples.points_W.size());

  // Support area: the convex hull (in the image) of the support's inlier cells, taking its
  // largest connected piece and the pieces at least a fifth as large (a table split by objects).
  cv::Mat inlier_grid(samples.grid, CV_8UC1, cv::Scalar(0));
  for (int i : fit.support.inliers)
    inlier_grid.at<unsigned char>(samples.cells[static_cast<std::size_t>(i)]) = 255;
  cv::morphologyEx(inlier_grid, inlier_grid, cv::MORPH_OPEN,
                   cv::Mat::ones(3, 3, CV_8UC1));  // drop speckles
  cv::Mat labels, stats, centroids;
  const int n_comp =
      cv::connectedComponentsWithStats(inlier_grid, labels, stats, centroids, 8, CV_32S);
  int largest_area = 0;
  for (int k = 1; k < n_comp; ++k)
    largest_area = std::max(largest_area, stats.at<int>(k, cv::CC_STAT_AREA));
  std::vector<cv::Point> hull_src;
  for (int r = 0; r < labels.rows; ++r) {
    for (int q = 0; q < labels.cols; ++q) {
      const int k = labels.at<int>(r, q);
      if (k > 0 && 5 * stats.at<int>(k, cv::CC_STAT_AREA) >= largest_area)
        hull_src.emplace_back(q * stride, r * stride);
    }
  }
  cv::Mat support_area(size, CV_8UC1, cv::Scalar(0));
  if (hull_src.size() >= 3) {
    std::vector<cv::Point> hull;
    cv::convexHull(hull_src, hull);
    cv::fillConvexPoly(support_area, hull, cv::Scalar(255));
  }

  // Heights of every pixel, and the support context: usable height, and the pixel or its foot on
  // the support plane inside the support area.
  out.height_m = cv::Mat(size, CV_32FC1, cv::Scalar(kNaN));
  out.support_context = cv::Mat(size, CV_8UC1, cv::Scalar(0));
  const Eigen::Isometry3d X_CW = frame.X_WC.inverse();
  const Eigen::Vector3d& n_W = support.normal;
  for (int v = 0; v < size.height; ++v) {
    const float* z_row = frame.depth_m.ptr<float>(v);
    float* h_row = out.height_m.ptr<float>(v);
    unsigned char* c_row = out.support_context.ptr<unsigned char>(v);
    const unsigned char* a_row = support_area.ptr<unsigned char>(v);
    for (int u = 0; u < size.width; ++u) {
      const float z = z_row[u];
      if (!usableDepth(z, config)) continue;
      const Eigen::Vector3d p_W = frame.X_WC * frame.camera.backProject(u, v, z);
      const double h = support.signedDistance(p_W);
      h_row[u] = static_cast<float>(h);
      if (h < config.min_height_m || h > config.max_height_m) continue;
      bool over = a_row[u] != 0;
      if (!over) {
        const std::optional<Eigen::Vector2d> foot = frame.camera.project(X_CW * (p_W - h * n_W));
        if (foot) {
          const int fu = static_cast<int>(std::lround(foot->x()));
          const int fv = static_cast<int>(std::lround(foot->y()));
          over = fu >= 0 && fv >= 0 && fu < size.width && fv < size.height &&
                 support_area.at<unsigned char>(fv, fu) != 0;
        }
      }
      if (over) c_row[u] = 255;
    }
  }

  // §3.1.4: bins at several scales, each compared with its eight neighbours, summed over scales.
  out.local_height = cv::Mat(size, CV_32FC1, cv::Scalar(0.0f));
  cv::Mat defined(size, CV_8UC1, cv::Scalar(0));
  for (int bin_px : config.bin_sizes_px) {
    const int bin = std::max(1, static_cast<int>(std::lround(bin_px * width_scale)));
    addLocalHeightAtScale(out.height_m, out.support_context, bin, config.min_bin_fill,
                          out.local_height, defined);
  }
  out.local_height.setTo(kNaN, defined == 0);
  out.valid = true;
  return out;
}

bool liesHigherThanSurroundings(const HeightMap& map, const std::vector<cv::Point>& pixels,
                                const HeightFilterConfig& config, double* score) {
  if (std::string e = config.validate(); !e.empty()) NUDGE_FAIL("HeightFilterConfig: ", e);
  if (score != nullptr) *score = 0.0;
  if (!map.valid || pixels.empty()) return false;
  NUDGE_CHECK(map.height_m.type() == CV_32FC1 && map.local_height.type() == CV_32FC1 &&
                  map.support_context.type() == CV_8UC1 &&
                  map.height_m.size() == map.local_height.size() &&
                  map.height_m.size() == map.support_context.size(),
              "liesHigherThanSurroundings: the HeightMap's images are inconsistent (not from "
              "computeHeightMap?)");
  const cv::Rect bounds(0, 0, map.height_m.cols, map.height_m.rows);

  std::size_t with_depth = 0, in_context = 0, with_local = 0;
  double height_sum = 0.0, local_sum = 0.0;
  for (const cv::Point& p : pixels) {
    NUDGE_CHECK(bounds.contains(p), "liesHigherThanSurroundings: pixel (", p.x, ", ", p.y,
                ") is outside the ", bounds.width, "x", bounds.height, " height map");
    if (std::isnan(map.height_m.at<float>(p))) continue;
    ++with_depth;
    if (map.support_context.at<unsigned char>(p) == 0) continue;
    ++in_context;
    height_sum += map.height_m.at<float>(p);
    const float l = map.local_height.at<float>(p);
    if (!std::isnan(l)) {
      ++with_local;
      local_sum += l;
    }
  }
  const double n = static_cast<double>(pixels.size());
  if (static_cast<double>(with_depth) < config.min_valid_fraction * n || with_depth == 0)
    return false;
  if (static_cast<double>(in_context) <
          config.min_context_fraction * static_cast<double>(with_depth) ||
      in_context == 0 || with_local == 0) {
    return false;
  }
  const double mean_local = local_sum / static_cast<double>(with_local);
  const double mean_height = height_sum / static_cast<double>(in_context);
  if (score != nullptr) *score = mean_local;
  return mean_local > config.min_local_height_m && mean_height > config.min_height_above_support_m;
}

}  // namespace nudge
