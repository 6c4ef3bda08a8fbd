#include "nudge/hypotheses/color_regions.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <utility>

#include "nudge/core/check.hpp"

namespace nudge {

namespace {

/// The reference image area the pixel counts of ColorRegionConfig are given for.
constexpr double kReferenceArea = 640.0 * 480.0;

/// A region's pixels as sorted linear indices y * width + x, for fast set intersection.
std::vector<std::int64_t> sortedIndices(const ImageRegion& region, std::int64_t width) {
  std::vector<std::int64_t> idx;
  idx.reserve(region.pixels.size());
  for (const cv::Point& p : region.pixels)
    idx.push_back(static_cast<std::int64_t>(p.y) * width + p.x);
  std::sort(idx.begin(), idx.end());
  return idx;
}

std::size_t intersectionSize(const std::vector<std::int64_t>& a,
                             const std::vector<std::int64_t>& b) {
  std::size_t n = 0;
  auto ia = a.begin();
  auto ib = b.begin();
  while (ia != a.end() && ib != b.end()) {
    if (*ia < *ib) {
      ++ia;
    } else if (*ib < *ia) {
      ++ib;
    } else {
      ++n;
      ++ia;
      ++ib;
    }
  }
  return n;
}

/// Chi-squared distance of two colours scaled to [0, 1] (Forssén 2007, eq. 1):
/// sum over the channels of (a_k - b_k)^2 / (a_k + b_k).
inline float chi2Distance(const cv::Vec3f& a, const cv::Vec3f& b) {
  float d = 0.0f;
  for (int k = 0; k < 3; ++k) {
    const float s = a[k] + b[k];
    if (s > 0.0f) d += (a[k] - b[k]) * (a[k] - b[k]) / s;
  }
  return d;
}

/// One state of a region in the evolution's component tree: the region as it is from the end of
/// `step` until its parent state replaces it.
struct MscrNode {
  int step = 0;
  int area = 0;
  int head = 0;     ///< root pixel; the state's pixels are the first `area` list entries from it
  int parent = -1;  ///< the state it becomes part of next
  int main_child = -1;     ///< the largest of the states it was made from (its previous state)
  float variation = 0.0f;  ///< relative area growth until `delta` steps later
};

/// Maximally stable colour regions (Forssén 2007) of a BGR image: agglomerative clustering of
/// pixels along 4-neighbour edges in order of increasing chi-squared colour distance, in
/// max_evolution steps of equally many edges; each region's state after each step in which it
/// changed is a node of a component tree. A state is maximally stable (MSER's rule, Matas et al.
/// 2002) if its area grows by at most max_variation within `delta` steps and this growth is a
/// local minimum along the region's chain of states. Nested stable states closer than
/// min_diversity are thinned to the more stable one. Returns each region as linear pixel indices.
std::vector<std::vector<int>> extractMscr(const cv::Mat& bgr, int min_area, int max_area,
                                          const ColorRegionConfig& config) {
  const int w = bgr.cols, h = bgr.rows, n = w * h;

  // Edge significances: chi-squared distances between 4-neighbours (optionally blurred).
  cv::Mat colour;
  bgr.convertTo(colour, CV_32FC3, 1.0 / 255.0);
  cv::Mat dx(h, w - 1, CV_32FC1), dy(h - 1, w, CV_32FC1);
  for (int y = 0; y < h; ++y) {
    const cv::Vec3f* c = colour.ptr<cv::Vec3f>(y);
    float* px = dx.ptr<float>(y);
    for (int x = 0; x + 1 < w; ++x) px[x] = chi2Distance(c[x], c[x + 1]);
    if (y + 1 < h) {
      const cv::Vec3f* below = colour.ptr<cv::Vec3f>(y + 1);
      float* py = dy.ptr<float>(y);
      for (int x = 0; x < w; ++x) py[x] = chi2Distance(c[x], below[x]);
    }
  }
  if (config.edge_blur_size > 1) {
    const cv::Size k(config.edge_blur_size, config.edge_blur_size);
    cv::GaussianBlur(dx, dx, k, 0.0, 0.0, cv::BORDER_REFLECT_101);
    cv::GaussianBlur(dy, dy, k, 0.0, 0.0, cv::BORDER_REFLECT_101);
  }

  // Edges as 64-bit keys: the float's bits (non-negative floats order like their bit patterns)
  // above the edge id 2p (pixel p to its right neighbour) or 2p + 1 (to the one below). Sorting
  // the keys is a total order, the same with every standard library, and faster than structs.
  std::vector<std::uint64_t> edges;
  edges.reserve(2 * static_cast<std::size_t>(n));
  const auto key = [](float chi, int id) {
    chi = std::max(chi, 0.0f);
    std::uint32_t bits = 0;
    std::memcpy(&bits, &chi, sizeof bits);
    return (static_cast<std::uint64_t>(bits) << 32) | static_cast<std::uint32_t>(id);
  };
  for (int y = 0; y < h; ++y) {
    const float* px = dx.ptr<float>(y);
    for (int x = 0; x + 1 < w; ++x) edges.push_back(key(px[x], 2 * (y * w + x)));
    if (y + 1 < h) {
      const float* py = dy.ptr<float>(y);
      for (int x = 0; x < w; ++x) edges.push_back(key(py[x], 2 * (y * w + x) + 1));
    }
  }
  std::sort(edges.begin(), edges.end());
  const std::size_t n_edges = edges.size();
  const auto chiBits = [&](std::size_t i) { return edges[i] >> 32; };

  // The evolution's steps: step t merges the edges up to the ((t + 1) / T)-quantile of all edge
  // significances (extended over ties), so that every step processes the same number of edges.
  // Forssén aims at this with the chi2(3) quantiles times the mean edge (as OpenCV does); the
  // empirical quantiles reach it exactly, also when the edges are not chi2-distributed (a smooth
  // background with a few strong edges, whose tail the chi2 thresholds never reach). The last
  // step takes all remaining edges, so the evolution ends in one region.
  const int steps = config.max_evolution;
  std::vector<std::size_t> step_end(steps, n_edges);
  for (int t = 0; t + 1 < steps; ++t) {
    std::size_t k = (static_cast<std::size_t>(t) + 1) * n_edges / static_cast<std::size_t>(steps);
    while (k > 0 && k < n_edges && chiBits(k) == chiBits(k - 1)) ++k;
    step_end[t] = k;
  }

  // Union-find (union by size, ties to the lower index; path halving) with a singly linked pixel
  // list per region. The absorbed region's list is appended after the surviving region's tail, so
  // the first `area` entries from a state's head remain exactly that state's pixels.
  std::vector<int> parent(n), size(n, 1), next(n, -1), tail(n);
  std::vector<int> cur_node(n, -1);      // a root's latest state (-1: a single pixel, no state yet)
  std::vector<int> touched_step(n, -1);  // the step in which a root last changed
  std::vector<int> pending(n, -1);       // first of a root's states that end in this step
  for (int i = 0; i < n; ++i) parent[i] = tail[i] = i;
  const auto find = [&](int x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  std::vector<MscrNode> nodes;
  std::vector<int> sibling;  // next state in the same pending chain
  nodes.reserve(n);
  sibling.reserve(n);
  std::vector<int> touched;
  std::size_t e = 0;
  for (int t = 0; t < steps && e < n_edges; ++t) {
    touched.clear();
    const auto touch = [&](int root) {
      if (touched_step[root] == t) return;
      touched_step[root] = t;
      touched.push_back(root);
      pending[root] = cur_node[root];  // its state so far ends in this step (if it had one)
    };
    // Merge this step's edges.
    for (; e < step_end[t]; ++e) {
      const int id = static_cast<int>(edges[e] & 0xffffffffu);
      const int pa = id / 2;
      int ra = find(pa), rb = find(id % 2 == 0 ? pa + 1 : pa + w);
      if (ra == rb) continue;
      touch(ra);
      touch(rb);
      if (size[ra] < size[rb] || (size[ra] == size[rb] && rb < ra)) std::swap(ra, rb);
      parent[rb] = ra;
      size[ra] += size[rb];
      next[tail[ra]] = rb;
      tail[ra] = tail[rb];
      if (pending[rb] >= 0) {  // the absorbed root's ending states join the survivor's
        int last = pending[rb];
        while (sibling[last] >= 0) last = sibling[last];
        sibling[last] = pending[ra];
        pending[ra] = pending[rb];
        pending[rb] = -1;
      }
    }
    // One new state per region that changed, the parent of the states that ended in it.
    for (int root : touched) {
      if (parent[root] != root) continue;  // absorbed later in the same step
      MscrNode node;
      node.step = t;
      node.area = size[root];
      node.head = root;
      const int id = static_cast<int>(nodes.size());
      for (int c = pending[root]; c >= 0; c = sibling[c]) {
        nodes[c].parent = id;
        if (node.main_child < 0 || nodes[c].area > nodes[node.main_child].area) node.main_child = c;
      }
      nodes.push_back(node);
      sibling.push_back(-1);
      cur_node[root] = id;
      pending[root] = -1;
    }
  }

  // Variation of each state: relative area growth until `delta` steps later (MSER).
  for (MscrNode& node : nodes) {
    const MscrNode* later = &node;
    while (later->parent >= 0 && nodes[later->parent].step <= node.step + config.delta)
      later = &nodes[later->parent];
    node.variation = static_cast<float>(later->area - node.area) / static_cast<float>(node.area);
  }
  // Maximally stable: variation at most max_variation and a local minimum along the chain.
  const std::size_t n_nodes = nodes.size();
  std::vector<char> stable(n_nodes, 0);
  for (std::size_t i = 0; i < n_nodes; ++i) {
    const MscrNode& node = nodes[i];
    if (node.area < min_area || node.area > max_area || node.variation > config.max_variation)
      continue;
    if (node.parent >= 0 && nodes[node.parent].variation < node.variation) continue;
    if (node.main_child >= 0 && nodes[node.main_child].variation < node.variation) continue;
    stable[i] = 1;
  }
  // Diversity: of a stable state and its nearest stable ancestor whose areas differ by less than
  // min_diversity of the ancestor's, only the more stable stays (the larger on a tie).
  std::vector<char> keep = stable;
  for (std::size_t i = 0; i < n_nodes; ++i) {
    if (!stable[i]) continue;
    int anc = nodes[i].parent;
    while (anc >= 0 && !stable[anc]) anc = nodes[anc].parent;
    if (anc < 0) continue;
    const MscrNode& p = nodes[anc];
    if (static_cast<double>(p.area - nodes[i].area) / p.area >= config.min_diversity) continue;
    if (nodes[i].variation < p.variation) {
      keep[anc] = 0;
    } else {
      keep[i] = 0;
    }
  }

  std::vector<std::vector<int>> regions;
  for (std::size_t i = 0; i < n_nodes; ++i) {
    if (!keep[i]) continue;
    std::vector<int> pixels(nodes[i].area);
    for (int k = 0, p = nodes[i].head; k < nodes[i].area; ++k, p = next[p]) pixels[k] = p;
    regions.push_back(std::move(pixels));
  }
  return regions;
}

}  // namespace

std::string ColorRegionConfig::validate() const {
  std::ostringstream os;
  if (min_area_px < 1) {
    os << "min_area_px = " << min_area_px << " must be >= 1";
  } else if (max_area_px <= min_area_px) {
    os << "max_area_px = " << max_area_px << " must be > min_area_px = " << min_area_px;
  } else if (delta < 1) {
    os << "delta = " << delta << " must be >= 1";
  } else if (!(max_variation > 0.0)) {
    os << "max_variation = " << max_variation << " must be > 0";
  } else if (!(min_diversity >= 0.0 && min_diversity < 1.0)) {
    os << "min_diversity = " << min_diversity << " must be in [0, 1)";
  } else if (max_evolution < 1) {
    os << "max_evolution = " << max_evolution << " must be >= 1";
  } else if (!(area_threshold >= 1.0)) {
    os << "area_threshold = " << area_threshold << " must be >= 1";
  } else if (!(min_margin >= 0.0)) {
    os << "min_margin = " << min_margin << " must be >= 0";
  } else if (edge_blur_size < 0 || (edge_blur_size > 0 && edge_blur_size % 2 == 0)) {
    os << "edge_blur_size = " << edge_blur_size << " must be 0 or a positive odd number";
  } else if (downscale != 1 && downscale != 2 && downscale != 4) {
    os << "downscale = " << downscale << " must be 1, 2 or 4";
  } else if (!(duplicate_iou > 0.0 && duplicate_iou <= 1.0)) {
    os << "duplicate_iou = " << duplicate_iou << " must be in (0, 1]";
  }
  return os.str();
}

std::vector<ImageRegion> removeDuplicateRegions(std::vector<ImageRegion> regions, double max_iou) {
  NUDGE_CHECK(max_iou > 0.0 && max_iou <= 1.0, "removeDuplicateRegions: max_iou = ", max_iou,
              " must be in (0, 1]");
  std::stable_sort(regions.begin(), regions.end(),
                   [](const ImageRegion& a, const ImageRegion& b) { return a.area() > b.area(); });
  std::int64_t width = 1;
  for (const ImageRegion& r : regions) width = std::max<std::int64_t>(width, r.box.x + r.box.width);

  // Sorted pixel indices are built only for regions that meet a comparison (same size range,
  // overlapping boxes); most pairs are settled by area and box alone.
  std::vector<ImageRegion> kept;
  std::vector<std::vector<std::int64_t>> kept_idx;
  for (ImageRegion& candidate : regions) {
    if (candidate.pixels.empty()) continue;
    std::vector<std::int64_t> idx;
    const double area = static_cast<double>(candidate.area());
    bool duplicate = false;
    // Kept regions are at least as large; IoU > max_iou needs area >= max_iou * kept area, and
    // kept areas grow towards the front, so scan backwards until they are too large.
    for (std::size_t k = kept.size(); k-- > 0;) {
      const double kept_area = static_cast<double>(kept[k].area());
      if (area < max_iou * kept_area) break;
      if ((kept[k].box & candidate.box).empty()) continue;
      if (idx.empty()) idx = sortedIndices(candidate, width);
      if (kept_idx[k].empty()) kept_idx[k] = sortedIndices(kept[k], width);
      const double inter = static_cast<double>(intersectionSize(idx, kept_idx[k]));
      if (inter / (area + kept_area - inter) > max_iou) {
        duplicate = true;
        break;
      }
    }
    if (duplicate) continue;
    kept.push_back(std::move(candidate));
    kept_idx.push_back(std::move(idx));
  }
  return kept;
}

std::vector<ImageRegion> findColorRegions(const cv::Mat& bgr, const ColorRegionConfig& config) {
  if (std::string e = config.validate(); !e.empty()) NUDGE_FAIL("ColorRegionConfig: ", e);
  NUDGE_CHECK(!bgr.empty(), "findColorRegions: the image is empty");
  NUDGE_CHECK(bgr.type() == CV_8UC3, "findColorRegions: the image must be CV_8UC3 (BGR), got type ",
              bgr.type(), " with ", bgr.channels(), " channels");

  // Area limits scaled from 640x480 to this image.
  const double area_scale = static_cast<double>(bgr.total()) / kReferenceArea;
  const double min_area = std::max(1.0, config.min_area_px * area_scale);
  const double max_area = config.max_area_px * area_scale;
  if (static_cast<double>(bgr.total()) < min_area || bgr.cols < 3 || bgr.rows < 3) return {};

  // MSCR resolution: shrink by `downscale`, but never below 3x3 (cv::MSER's minimum).
  int factor = config.downscale;
  while (factor > 1 && (bgr.cols / factor < 3 || bgr.rows / factor < 3)) factor /= 2;
  cv::Mat small;
  if (factor > 1) {
    // INTER_AREA averages each factor x factor block, the right low-pass for the shrink.
    cv::resize(bgr, small,
               cv::Size((bgr.cols + factor - 1) / factor, (bgr.rows + factor - 1) / factor), 0, 0,
               cv::INTER_AREA);
  } else {
    small = bgr;
  }
  const double f2 = static_cast<double>(factor) * factor;
  const int small_min = std::max(1, static_cast<int>(std::lround(min_area / f2)));
  const int small_max = std::max(small_min + 1, static_cast<int>(std::lround(max_area / f2)));

  // §3.1.1: maximally stable colour regions at the MSCR resolution.
  std::vector<ImageRegion> found;
  if (config.engine == ColorRegionEngine::kNudge) {
    for (const std::vector<int>& idx : extractMscr(small, small_min, small_max, config)) {
      std::vector<cv::Point> pts;
      pts.reserve(idx.size());
      for (int i : idx) pts.emplace_back(i % small.cols, i / small.cols);
      found.push_back(makeImageRegion(std::move(pts)));
    }
  } else {
    // cv::MSER on CV_8UC3 runs Forssén's MSCR (with the shortcomings listed at the enum).
    cv::Ptr<cv::MSER> mser = cv::MSER::create(
        config.delta, small_min, small_max, config.max_variation, config.min_diversity,
        config.max_evolution, config.area_threshold, config.min_margin, config.edge_blur_size);
    std::vector<std::vector<cv::Point>> msers;
    std::vector<cv::Rect> boxes;
    mser->detectRegions(small, msers, boxes);
    for (std::vector<cv::Point>& pts : msers) found.push_back(makeImageRegion(std::move(pts)));
  }
  // Near-duplicates removed at the MSCR resolution (factor^2 fewer pixels to compare).
  found = removeDuplicateRegions(std::move(found), config.duplicate_iou);

  // Back to full resolution: every MSCR pixel becomes its factor x factor block (clipped).
  if (factor == 1) {
    std::erase_if(found, [&](const ImageRegion& r) {
      return static_cast<double>(r.area()) < min_area || static_cast<double>(r.area()) > max_area;
    });
    return found;
  }
  std::vector<ImageRegion> regions;
  regions.reserve(found.size());
  for (const ImageRegion& r : found) {
    std::vector<cv::Point> full;
    full.reserve(r.pixels.size() * static_cast<std::size_t>(f2));
    for (const cv::Point& p : r.pixels) {
      for (int dy = 0; dy < factor; ++dy) {
        const int y = p.y * factor + dy;
        if (y >= bgr.rows) break;
        for (int dx = 0; dx < factor; ++dx) {
          const int x = p.x * factor + dx;
          if (x >= bgr.cols) break;
          full.emplace_back(x, y);
        }
      }
    }
    if (static_cast<double>(full.size()) < min_area || static_cast<double>(full.size()) > max_area)
      continue;
    regions.push_back(makeImageRegion(std::move(full)));
  }
  return regions;
}

}  // namespace nudge
