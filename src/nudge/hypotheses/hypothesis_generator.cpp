#include "nudge/hypotheses/hypothesis_generator.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>
#include <functional>
#include <future>
#include <limits>
#include <opencv2/core.hpp>
#include <sstream>
#include <thread>
#include <utility>

#include "nudge/core/check.hpp"
#include "nudge/core/rng.hpp"
#include "nudge/geometry/parallel.hpp"

namespace nudge {

const char* toString(ObjectHypothesis::Cue cue) {
  switch (cue) {
    case ObjectHypothesis::Cue::kColorRegion:
      return "color_region";
    case ObjectHypothesis::Cue::kPlane:
      return "plane";
    case ObjectHypothesis::Cue::kSphere:
      return "sphere";
    case ObjectHypothesis::Cue::kCylinder:
      return "cylinder";
    case ObjectHypothesis::Cue::kSalient:
      return "salient";
  }
  return "unknown";
}

void updateHypothesisSummary(ObjectHypothesis& h) {
  h.centroid_W.setZero();
  h.extent_m.setZero();
  h.max_radius_m = 0.0;
  if (h.points.empty()) return;
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
  for (const Eigen::Vector3f& p : h.points.points_W) {
    const Eigen::Vector3d q = p.cast<double>();
    h.centroid_W += q;
    lo = lo.cwiseMin(q);
    hi = hi.cwiseMax(q);
  }
  h.centroid_W /= static_cast<double>(h.points.size());
  h.extent_m = hi - lo;
  for (const Eigen::Vector3f& p : h.points.points_W)
    h.max_radius_m = std::max(h.max_radius_m, (p.cast<double>() - h.centroid_W).norm());
}

std::string HypothesisConfig::validate() const {
  std::ostringstream os;
  const auto sub = [&](const char* name, const std::string& e) {
    if (!e.empty() && os.tellp() == 0) os << name << "." << e;
  };
  sub("cloud", cloud.validate());
  sub("normals", normals.validate());
  sub("color", color.validate());
  sub("saliency", saliency.validate());
  sub("height", height.validate());
  sub("planes", planes.validate());
  sub("sphere", sphere.validate());
  sub("cylinder", cylinder.validate());
  sub("primitive_clustering", primitive_clustering.validate());
  sub("region_clustering", region_clustering.validate());
  if (os.tellp() != 0) return os.str();
  if (!(min_point_height_m >= 0.0 && min_point_height_m < 0.5))
    os << "min_point_height_m = " << min_point_height_m << " must be in [0, 0.5) m";
  else if (!(min_clear_height_m > 0.0))
    os << "min_clear_height_m = " << min_clear_height_m << " must be > 0 m";
  else if (max_spheres < 0)
    os << "max_spheres = " << max_spheres << " must be >= 0";
  else if (max_cylinders < 0)
    os << "max_cylinders = " << max_cylinders << " must be >= 0";
  else if (!(min_extent_m >= 0.0))
    os << "min_extent_m = " << min_extent_m << " must be >= 0";
  else if (!(max_extent_m > min_extent_m))
    os << "max_extent_m = " << max_extent_m << " must be > min_extent_m = " << min_extent_m;
  else if (min_points < 1)
    os << "min_points = " << min_points << " must be >= 1";
  else if (!(duplicate_iou > 0.0 && duplicate_iou <= 1.0))
    os << "duplicate_iou = " << duplicate_iou << " must be in (0, 1]";
  else if (max_hypotheses < 1)
    os << "max_hypotheses = " << max_hypotheses << " must be >= 1";
  else if (!(novelty_overlap > 0.0 && novelty_overlap <= 1.0))
    os << "novelty_overlap = " << novelty_overlap << " must be in (0, 1]";
  else if (num_threads < 0)
    os << "num_threads = " << num_threads << " must be >= 0 (0 = all hardware threads)";
  return os.str();
}

namespace {

using Cue = ObjectHypothesis::Cue;
using Clock = std::chrono::steady_clock;

double msSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

/// A hypothesis before filtering: indices into the full stride-2 cloud, ascending.
struct Candidate {
  Cue cue = Cue::kColorRegion;
  std::vector<int> points;
  double score = 0.0;  ///< §3.1.4 mean local height [m]
};

/// The part of an organized cloud at `keep` (indices into it, ascending), with the same grid.
OrganizedCloud subCloud(const OrganizedCloud& full, const std::vector<int>& keep) {
  OrganizedCloud sub;
  sub.width = full.width;
  sub.height = full.height;
  sub.stride = full.stride;
  sub.camera = full.camera;
  sub.X_WC = full.X_WC;
  sub.cloud = full.cloud.subset(keep);
  std::vector<int> new_index(full.cloud.size(), -1);
  for (std::size_t k = 0; k < keep.size(); ++k) new_index[keep[k]] = static_cast<int>(k);
  sub.index.assign(full.index.size(), -1);
  for (std::size_t c = 0; c < full.index.size(); ++c) {
    if (full.index[c] >= 0) sub.index[c] = new_index[full.index[c]];
  }
  return sub;
}

/// Indices of sub-cloud points mapped back to the full cloud, ascending.
std::vector<int> toFull(const std::vector<int>& sub_indices, const std::vector<int>& keep) {
  std::vector<int> out;
  out.reserve(sub_indices.size());
  for (const int i : sub_indices) out.push_back(keep[i]);
  std::sort(out.begin(), out.end());
  return out;
}

/// Robust largest side: the 2nd-98th percentile range of each coordinate, maximized over axes.
double robustMaxExtent(const PointCloud& cloud, const std::vector<int>& idx) {
  if (idx.empty()) return 0.0;
  std::vector<float> v(idx.size());
  double best = 0.0;
  for (int axis = 0; axis < 3; ++axis) {
    for (std::size_t k = 0; k < idx.size(); ++k) v[k] = cloud.points_W[idx[k]][axis];
    const std::size_t lo = (v.size() - 1) * 2 / 100, hi = (v.size() - 1) * 98 / 100;
    std::nth_element(v.begin(), v.begin() + static_cast<long>(lo), v.end());
    const float a = v[lo];
    std::nth_element(v.begin(), v.begin() + static_cast<long>(hi), v.end());
    best = std::max(best, static_cast<double>(v[hi] - a));
  }
  return best;
}

}  // namespace

HypothesisResult generateHypotheses(const RgbdFrame& input, const HypothesisConfig& config) {
  const Clock::time_point t_start = Clock::now();
  if (std::string e = config.validate(); !e.empty()) NUDGE_FAIL("HypothesisConfig: ", e);
  if (std::string e = input.validate(); !e.empty()) NUDGE_FAIL("generateHypotheses: frame: ", e);
  NUDGE_CHECK(input.color.cols >= 16 && input.color.rows >= 16, "generateHypotheses: the frame is ",
              input.color.cols, "x", input.color.rows,
              " px; at least 16x16 px are needed to hold an object");
  HypothesisResult result;
  result.candidates_per_cue.assign(5, 0);

  // Non-finite depths count as invalid (0), as in the frame directory format.
  const RgbdFrame* frame_ptr = &input;
  RgbdFrame sanitized;
  {
    const bool all_finite = cv::checkRange(input.depth_m, true, nullptr, -1e30, 1e30);
    if (!all_finite) {
      sanitized = input;
      sanitized.depth_m = input.depth_m.clone();
      sanitized.depth_m.forEach<float>([](float& z, const int*) {
        if (!std::isfinite(z)) z = 0.0f;
      });
      frame_ptr = &sanitized;
    }
  }
  const RgbdFrame& frame = *frame_ptr;
  {
    const cv::Mat usable =
        (frame.depth_m >= config.cloud.min_depth_m) & (frame.depth_m <= config.cloud.max_depth_m);
    if (cv::countNonZero(usable) == 0) {
      result.message = "no valid depth in [" + std::to_string(config.cloud.min_depth_m) + ", " +
                       std::to_string(config.cloud.max_depth_m) + "] m in the frame";
      result.ms.total_ms = msSince(t_start);
      return result;
    }
  }

  // ---- Two threads. Worker: height map (§3.1.4), colour regions (§3.1.1), then spheres and
  // cylinders (§3.1.2). Main: cloud and normals, the non-support cloud (once the height map is
  // there), then planes (§3.1.2). Each stage writes only its own outputs and the two RANSAC
  // streams have their own generators, so the result does not depend on the thread count.
  const int threads = std::min(2, detail::resolveThreads(config.num_threads));
  HeightMap map;
  std::vector<ImageRegion> color_regions;
  OrganizedCloud objects;  // the non-support points
  std::vector<int> keep;   // their indices in the full cloud
  bool objects_ok = false;
  std::vector<Candidate> round_candidates;  // spheres, then cylinders
  std::exception_ptr height_error, color_error, round_error;
  std::promise<void> height_done, objects_done;
  std::future<void> height_ready = height_done.get_future();
  std::future<void> objects_ready = objects_done.get_future();
  bool objects_signalled = false;
  const auto signalObjects = [&]() {
    if (!objects_signalled) {
      objects_signalled = true;
      objects_done.set_value();
    }
  };

  auto height_job = [&]() {
    try {
      const Clock::time_point t0 = Clock::now();
      map = computeHeightMap(frame, config.height);
      result.ms.height_ms = msSince(t0);
    } catch (...) {
      height_error = std::current_exception();
    }
    height_done.set_value();
  };
  auto color_job = [&]() {
    try {
      const Clock::time_point t0 = Clock::now();
      color_regions = findColorRegions(frame.color, config.color);
      result.ms.color_ms = msSince(t0);
    } catch (...) {
      color_error = std::current_exception();
    }
  };
  // Spheres and cylinders are searched among all non-support points, not only those in no plane:
  // with a 5 mm band and 30 deg normal tolerance a plane takes a ~60 deg strip of every can.
  auto round_job = [&]() {
    try {
      SphereRansacConfig sphere_config = config.sphere;
      CylinderRansacConfig cylinder_config = config.cylinder;
      sphere_config.num_threads = 1;
      cylinder_config.num_threads = 1;
      Rng rng(config.seed ^ 0x9E3779B97F4A7C15ULL);  // independent of the planes' stream
      std::vector<int> remaining;
      remaining.reserve(objects.cloud.size());
      for (int i = 0; i < static_cast<int>(objects.cloud.size()); ++i) remaining.push_back(i);
      const auto takeInliers = [&](const std::vector<int>& inliers, Cue cue) {
        for (const std::vector<int>& c :
             euclideanClustersOrganized(objects, inliers, config.primitive_clustering))
          round_candidates.push_back({cue, toFull(c, keep), 0.0});
        std::vector<char> taken(objects.cloud.size(), 0);
        for (const int i : inliers) taken[i] = 1;
        std::erase_if(remaining, [&](int i) { return taken[i] != 0; });
      };
      Clock::time_point t0 = Clock::now();
      for (int k = 0; k < config.max_spheres; ++k) {
        if (static_cast<int>(remaining.size()) < sphere_config.min_inliers) break;
        const RansacResult<Sphere> fit =
            fitSphereRansac(objects.cloud, remaining, sphere_config, rng);
        if (!fit.found) break;
        takeInliers(fit.inliers, Cue::kSphere);
      }
      result.ms.spheres_ms = msSince(t0);
      t0 = Clock::now();
      for (int k = 0; k < config.max_cylinders; ++k) {
        if (static_cast<int>(remaining.size()) < cylinder_config.min_inliers) break;
        const RansacResult<Cylinder> fit =
            fitCylinderRansac(objects.cloud, remaining, cylinder_config, rng);
        if (!fit.found) break;
        takeInliers(fit.inliers, Cue::kCylinder);
      }
      result.ms.cylinders_ms = msSince(t0);
    } catch (...) {
      round_error = std::current_exception();
    }
  };

  std::thread worker;
  if (threads > 1) {
    worker = std::thread([&]() {
      height_job();
      color_job();
      objects_ready.wait();
      if (objects_ok) round_job();
    });
  }
  // On every exit (also by exception) the worker is released and joined before the locals die.
  struct JoinGuard {
    std::thread& t;
    const std::function<void()> release;
    ~JoinGuard() {
      release();
      if (t.joinable()) t.join();
    }
  } guard{worker, signalObjects};

  Clock::time_point t0 = Clock::now();
  OrganizedCloud cloud = makeOrganizedCloud(frame, config.cloud);
  NormalResult normals = estimateOrganizedNormals(cloud, config.normals);
  cloud.cloud.normals_W = std::move(normals.normals_W);
  result.ms.cloud_ms = msSince(t0);
  if (threads == 1) height_job();
  height_ready.wait();
  if (height_error) std::rethrow_exception(height_error);
  if (!map.valid) {
    result.message = "no support surface found: " + map.failure;
    signalObjects();
    if (worker.joinable()) worker.join();
    result.ms.total_ms = msSince(t_start);
    return result;
  }

  // Points above the support and inside its context (§3.1.2 searches "the cloud minus the
  // support plane"; the pushability filter would reject the background anyway).
  t0 = Clock::now();
  const std::size_t n_points = cloud.cloud.size();
  std::vector<char> above(n_points, 0);
  keep.reserve(n_points);
  for (std::size_t i = 0; i < n_points; ++i) {
    const Eigen::Vector2i& px = cloud.cloud.pixels[i];
    const float h = map.height_m.at<float>(px.y(), px.x());
    if (!std::isnan(h) && h >= config.min_point_height_m &&
        map.support_context.at<unsigned char>(px.y(), px.x()) != 0) {
      above[i] = 1;
      keep.push_back(static_cast<int>(i));
    }
  }
  objects = subCloud(cloud, keep);
  objects_ok = true;
  signalObjects();
  result.ms.height_ms += msSince(t0);

  // ---- §3.1.2 planes on the non-support cloud -------------------------------------------------
  std::vector<Candidate> candidates;
  PlaneExtractionConfig plane_config = config.planes;
  plane_config.ransac.num_threads = 1;  // the other core runs the image cue and the round shapes
  Rng rng(config.seed);
  t0 = Clock::now();
  if (static_cast<int>(objects.cloud.size()) >= plane_config.ransac.min_inliers) {
    PlaneExtractionResult planes = extractPlanes(objects, plane_config, rng);
    for (ExtractedPlane& p : planes.planes) {
      for (const std::vector<int>& c : p.clusters)
        candidates.push_back({Cue::kPlane, toFull(c, keep), 0.0});
    }
  }
  result.ms.planes_ms = msSince(t0);

  // ---- Join: colour regions, spheres and cylinders --------------------------------------------
  if (threads > 1) {
    worker.join();
  } else {
    color_job();
    round_job();
  }
  if (color_error) std::rethrow_exception(color_error);
  if (round_error) std::rethrow_exception(round_error);
  for (Candidate& c : round_candidates) candidates.push_back(std::move(c));
  const int stride = cloud.stride;
  const auto regionPoints = [&](const ImageRegion& region) {
    std::vector<int> idx;
    idx.reserve(region.area() / static_cast<std::size_t>(stride * stride) + 1);
    for (const cv::Point& p : region.pixels) {
      if (p.x % stride != 0 || p.y % stride != 0) continue;
      const int i = cloud.atPixel(p.x, p.y);
      if (i >= 0) idx.push_back(i);
    }
    std::sort(idx.begin(), idx.end());
    return idx;
  };

  // ---- §3.1.4 filter, object-like size, support points removed -------------------------------
  t0 = Clock::now();
  const cv::Size image_size = frame.color.size();
  std::vector<Candidate> passed;
  // `pixels` are the pixels the filter judges (the region's, or the points' for primitives).
  // §3.1.4's local comparison rejects an object lying against a taller one (its neighbour bins
  // are higher); an object standing well clear of the support is pushable all the same.
  const auto standsOnSupport = [&](const std::vector<cv::Point>& pixels) {
    std::size_t n = 0, on = 0;
    double sum = 0.0;
    for (const cv::Point& p : pixels) {
      const float h = map.height_m.at<float>(p);
      if (std::isnan(h)) continue;
      ++n;
      if (map.support_context.at<unsigned char>(p) == 0 || h > config.height.max_height_m) continue;
      ++on;
      sum += h;
    }
    return n > 0 && static_cast<double>(n) >= config.height.min_valid_fraction * pixels.size() &&
           static_cast<double>(on) >= config.height.min_context_fraction * n &&
           sum / static_cast<double>(on) >= config.min_clear_height_m;
  };
  const auto judge = [&](Candidate c, const std::vector<cv::Point>& pixels) {
    ++result.candidates_per_cue[static_cast<int>(c.cue)];
    double score = 0.0;
    if (!liesHigherThanSurroundings(map, pixels, config.height, &score) &&
        !standsOnSupport(pixels)) {
      return false;
    }
    std::erase_if(c.points, [&](int i) { return above[i] == 0; });
    if (static_cast<int>(c.points.size()) < config.min_points) return false;
    if (c.cue == Cue::kColorRegion || c.cue == Cue::kSalient) {
      // An image region can hold pieces of several surfaces at different depths (a strip of
      // background, flying pixels at depth edges): keep its largest 3-D connected component.
      std::vector<std::vector<int>> parts =
          euclideanClustersOrganized(cloud, c.points, config.region_clustering);
      if (parts.empty()) return false;
      c.points = std::move(parts.front());
      if (static_cast<int>(c.points.size()) < config.min_points) return false;
    }
    const double extent = robustMaxExtent(cloud.cloud, c.points);
    if (extent < config.min_extent_m || extent > config.max_extent_m) return false;
    c.score = score;
    passed.push_back(std::move(c));
    return true;
  };
  const auto pointPixels = [&](const std::vector<int>& idx) {
    std::vector<cv::Point> px;
    px.reserve(idx.size());
    for (const int i : idx) px.emplace_back(cloud.cloud.pixels[i].x(), cloud.cloud.pixels[i].y());
    return px;
  };
  for (Candidate& c : candidates) {
    const std::vector<cv::Point> px = pointPixels(c.points);
    judge(std::move(c), px);
  }
  for (const ImageRegion& r : color_regions)
    judge({Cue::kColorRegion, regionPoints(r), 0.0}, r.pixels);
  result.ms.filter_ms = msSince(t0);

  // ---- §3.1.3 salient regions not covered by the other cues ----------------------------------
  t0 = Clock::now();
  {
    cv::Mat covered(image_size, CV_8UC1, cv::Scalar(0));
    for (const Candidate& c : passed) {
      for (const int i : c.points) {
        const Eigen::Vector2i& px = cloud.cloud.pixels[i];
        const cv::Rect block = cv::Rect(px.x(), px.y(), stride, stride) &
                               cv::Rect(0, 0, image_size.width, image_size.height);
        covered(block).setTo(255);
      }
    }
    for (const ImageRegion& r : findSalientRegions(frame.color, config.saliency, covered))
      judge({Cue::kSalient, regionPoints(r), 0.0}, r.pixels);
  }
  result.ms.salient_ms = msSince(t0);

  // ---- Near-duplicates, selection, cap --------------------------------------------------------
  t0 = Clock::now();
  result.candidates_passed = static_cast<int>(passed.size());
  std::vector<int> kept;  // indices into `passed`, in cue order
  {
    std::vector<std::vector<int>> owners(n_points);  // kept candidates holding each point
    std::vector<int> inter(passed.size(), 0);
    std::vector<int> touched;
    for (std::size_t i = 0; i < passed.size(); ++i) {
      touched.clear();
      for (const int p : passed[i].points) {
        for (const int o : owners[p]) {
          if (inter[o]++ == 0) touched.push_back(o);
        }
      }
      bool duplicate = false;
      for (const int o : touched) {
        const double uni =
            static_cast<double>(passed[i].points.size() + passed[o].points.size()) - inter[o];
        if (inter[o] / uni > config.duplicate_iou) duplicate = true;
        inter[o] = 0;
      }
      if (duplicate) continue;
      kept.push_back(static_cast<int>(i));
      for (const int p : passed[i].points) owners[p].push_back(static_cast<int>(i));
    }
  }
  std::stable_sort(kept.begin(), kept.end(),
                   [&](int a, int b) { return passed[a].score > passed[b].score; });
  std::vector<int> selected;
  {
    std::vector<char> covered(n_points, 0), chosen(passed.size(), 0);
    for (const int i : kept) {
      if (static_cast<int>(selected.size()) >= config.max_hypotheses) break;
      std::size_t n_covered = 0;
      for (const int p : passed[i].points) n_covered += covered[p];
      if (static_cast<double>(n_covered) >=
          config.novelty_overlap * static_cast<double>(passed[i].points.size()))
        continue;
      selected.push_back(i);
      chosen[i] = 1;
      for (const int p : passed[i].points) covered[p] = 1;
    }
    for (const int i : kept) {
      if (static_cast<int>(selected.size()) >= config.max_hypotheses) break;
      if (!chosen[i]) selected.push_back(i);
    }
  }
  for (const int i : selected) {
    ObjectHypothesis h;
    h.id = static_cast<int>(result.hypotheses.size());
    h.cue = passed[i].cue;
    h.points = cloud.cloud.subset(passed[i].points);
    updateHypothesisSummary(h);
    result.hypotheses.push_back(std::move(h));
  }
  result.ms.filter_ms += msSince(t0);

  if (result.hypotheses.empty()) {
    int n = 0;
    for (const int c : result.candidates_per_cue) n += c;
    result.message = "nothing pushable: none of the " + std::to_string(n) +
                     " candidate regions lies higher than its surroundings (§3.1.4) with an "
                     "object-like size";
  }
  result.ms.total_ms = msSince(t_start);
  return result;
}

}  // namespace nudge
