#pragma once
// Creation of the initial object hypotheses of thesis §3.1: single-coloured regions (§3.1.1),
// geometric primitives -- planes, spheres, cylinders -- found by RANSAC in the point cloud without
// the support plane (§3.1.2), and salient regions not covered by those (§3.1.3), each kept only if
// it lies higher than its surroundings (§3.1.4), represented as coloured 3-D points (§3.1.5).

#include <cstdint>
#include <string>
#include <vector>

#include "nudge/core/rgbd_frame.hpp"
#include "nudge/geometry/clustering.hpp"
#include "nudge/geometry/normals.hpp"
#include "nudge/geometry/point_cloud.hpp"
#include "nudge/geometry/ransac.hpp"
#include "nudge/hypotheses/color_regions.hpp"
#include "nudge/hypotheses/height_filter.hpp"
#include "nudge/hypotheses/object_hypothesis.hpp"
#include "nudge/hypotheses/saliency.hpp"

namespace nudge {

/// Options of generateHypotheses(). The sub-configs are those of the cue functions; the defaults
/// below override some of their defaults for the stride-2 cloud the generator works on.
struct HypothesisConfig {
  /// The organized cloud all hypotheses are sampled from. Stride 2 (76 800 points at 640x480,
  /// ~2.5 mm apart at 0.8 m): RANSAC and clustering cost a quarter of full resolution, and a 2 cm
  /// object face still holds ~60 points.
  CloudConfig cloud = [] {
    CloudConfig c;
    c.pixel_stride = 2;
    return c;
  }();
  OrganizedNormalConfig normals;  ///< Gaussian image for the cylinders and the RANSAC normal tests
  ColorRegionConfig color;        ///< §3.1.1
  SaliencyConfig saliency;        ///< §3.1.3
  /// §3.1.4, also gives the support plane removed before RANSAC. min_plane_fraction is raised
  /// from 0.15 to 0.22: the filter takes the highest of the large parallel planes as the support
  /// (a table above the floor), so a large object face parallel to the table (a cracker box lying
  /// flat near the camera: 15 % and 18 % of the sampled points in simulated heaps 5 and 9 of
  /// `nudge eval hypotheses`) must not count as large. The supports themselves hold >= 39 % in
  /// simulated heaps 1-20 and >= 27 % in the 13 real frames (ucn_demo/000005's table, whose
  /// floor holds more); 0.22 lies between.
  HeightFilterConfig height = [] {
    HeightFilterConfig c;
    c.min_plane_fraction = 0.22;
    return c;
  }();

  /// Points less than this above the support plane, or outside its context (background, walls,
  /// the floor), are left out of the primitive search [m]: the table must not become a plane
  /// hypothesis, and 1.2 cm is ~3 sigma of the table's depth noise in the real frames (3-8 mm at
  /// 1-1.5 m) while even a lying can rises 6 cm. Hypotheses of every cue also drop such points
  /// (a colour region that leaks onto the table keeps only its part above it).
  double min_point_height_m = 0.012;

  /// §3.1.4 extension: a hypothesis whose mean height above the support is at least this passes
  /// the pushability filter even when its local height (against its eight neighbour bins) is
  /// low, as for an object lying against a taller one in a heap (a 3-cm tuna can beside a mug
  /// has local height < 1 mm). 2.5 cm: the bowls' insides of ucn_demo/000000 (~1 cm), which the
  /// local comparison is there to reject, stay below, while any object standing on the table
  /// as high as a lying can exceeds it.
  double min_clear_height_m = 0.025;

  /// §3.1.2 planes: iterative RANSAC planes on the non-support cloud, each split into connected
  /// components. Inlier count and cluster size are for the stride-2 cloud: 60 points are ~2 x 2 cm
  /// at 0.8 m.
  PlaneExtractionConfig planes = [] {
    PlaneExtractionConfig c;
    c.ransac.min_inliers = 60;
    // 300 samples: a face holding 20 % of the remaining points is hit by an all-inlier sample
    // with probability 1 - (1 - 0.2^3)^300 = 91 %; smaller faces less surely (the colour cue
    // covers them too). Bounds the cost of each of the max_planes searches.
    c.ransac.max_iterations = 300;
    c.max_planes = 16;
    c.clustering.min_size = 60;
    c.clustering.tolerance_m = 0.008;  // ~3 point spacings; gaps between objects are wider
    c.clustering.neighbor_radius_cells = 2;
    return c;
  }();
  /// §3.1.2 spheres on the non-support points, searched up to max_spheres times (inliers removed).
  SphereRansacConfig sphere = [] {
    SphereRansacConfig c;
    c.min_inliers = 80;
    c.min_radius_m = 0.02;
    c.max_radius_m = 0.12;
    c.sample_radius_m = 0.1;  // NAPSAC: small balls among many non-sphere points
    c.max_iterations = 400;   // ~1 ms per 10 samples over 20 000 points; see max_spheres
    return c;
  }();
  int max_spheres = 2;  ///< a heap rarely shows more than two balls or round fruit
  /// §3.1.2 cylinders on the non-support points not in a sphere, up to max_cylinders times.
  CylinderRansacConfig cylinder = [] {
    CylinderRansacConfig c;
    c.min_inliers = 80;
    c.min_radius_m = 0.015;
    c.max_radius_m = 0.1;
    c.sample_radius_m = 0.08;
    c.axis_iterations = 200;
    c.circle_iterations = 200;
    return c;
  }();
  int max_cylinders = 4;  ///< cans, bottles, cups: a heap of 8 objects holds a few
  /// Sphere and cylinder inliers are split into connected components like the planes (a model's
  /// inlier band can touch several objects); components below clustering.min_size are dropped.
  ClusterConfig primitive_clustering = [] {
    ClusterConfig c;
    c.min_size = 60;
    c.tolerance_m = 0.008;
    c.neighbor_radius_cells = 2;
    return c;
  }();

  /// The points of a colour or salient region are reduced to their largest connected component
  /// (a region can span surfaces at different depths: background seen past an object's edge,
  /// flying pixels). 1.5 cm links a surface seen at a slant on the stride-2 grid; min_size 1 so
  /// that every region keeps its main part.
  ClusterConfig region_clustering = [] {
    ClusterConfig c;
    c.min_size = 1;
    c.tolerance_m = 0.015;
    c.neighbor_radius_cells = 2;
    return c;
  }();

  /// Object-like size: the largest side of a hypothesis's box (its robust extent, the 2nd-98th
  /// percentile of each coordinate) must lie in this range [m]. 2 cm: the smallest thing a
  /// humanoid hand pushes deliberately; 30 cm: larger single surfaces are tables, walls, boards.
  double min_extent_m = 0.02;
  double max_extent_m = 0.30;
  /// A hypothesis needs at least this many points after the support is removed (on the stride-2
  /// grid: 40 points are ~0.4 % of an object at 0.8 m, ~1.5 x 1.5 cm).
  int min_points = 40;

  /// Of two hypotheses whose point sets overlap with intersection-over-union above this, only the
  /// one found first (by cue order: primitives, colour regions, salient regions) is kept. 0.7:
  /// regions differing by < 30 % of their points steer the same push (§3.2).
  double duplicate_iou = 0.7;
  /// At most this many hypotheses. Selection is greedy by the local-height score of §3.1.4, first
  /// among hypotheses that add mostly uncovered points (less than novelty_overlap of their points
  /// in already selected ones), then among the rest, so the cap thins out nested and overlapping
  /// regions before it drops anything on an object without a hypothesis yet.
  /// 60: the cap of the issue; most simulated heaps of 8 objects reach it.
  int max_hypotheses = 60;
  /// See max_hypotheses. 0.3: on simulated heaps 1-20 (`nudge eval hypotheses`) the objects
  /// found are 139 of 143 with 0.3 and 0.5 at the cap of 60; with a cap of 40, 137 with 0.3, 131
  /// with 0.7 (a stricter novelty rule spreads the first hypotheses over more objects).
  double novelty_overlap = 0.3;

  /// Threads: the image cues (colour regions) run on one, the geometric ones (cloud, normals,
  /// height map, RANSAC) on another. 0 = all hardware threads (2 are used at most); 1 = serial.
  /// Results do not depend on it.
  int num_threads = 0;
  /// Seed of the RANSAC draws (nudge::Rng), so that the same frame gives the same hypotheses.
  std::uint64_t seed = 1;

  /// Empty string if valid, otherwise a message naming field, value and constraint.
  std::string validate() const;
};

/// Wall-clock milliseconds of the stages of one generateHypotheses() call.
struct HypothesisTimings {
  double cloud_ms = 0.0;      ///< organized cloud + normals
  double height_ms = 0.0;     ///< height map (§3.1.4) and the support removal
  double color_ms = 0.0;      ///< colour regions (§3.1.1), concurrent with the geometric stages
  double planes_ms = 0.0;     ///< §3.1.2 planes
  double spheres_ms = 0.0;    ///< §3.1.2 spheres
  double cylinders_ms = 0.0;  ///< §3.1.2 cylinders
  double salient_ms = 0.0;    ///< §3.1.3
  double filter_ms = 0.0;     ///< §3.1.4 filter of all candidates, duplicates, selection
  double total_ms = 0.0;      ///< the whole call
};

/// Outcome of generateHypotheses().
struct HypothesisResult {
  std::vector<ObjectHypothesis> hypotheses;  ///< ids 0..n-1, in selection order
  /// Why there are no hypotheses (no valid depth, no support plane, nothing pushable); empty if
  /// there are some.
  std::string message;
  HypothesisTimings ms;
  /// Candidates per cue before filtering (index = Cue), and how many passed the filters.
  std::vector<int> candidates_per_cue;
  int candidates_passed = 0;
};

/// The initial object hypotheses of one RGB-D frame (§3.1). Throws nudge::Error for a malformed
/// frame (RgbdFrame::validate() fails, or smaller than 16x16 px) or an invalid config. A frame
/// without usable depth, without a support surface or with nothing higher than its surroundings
/// gives an empty result whose `message` says why. Non-finite depths count as invalid.
/// Deterministic for a given frame, config and seed, whatever num_threads.
HypothesisResult generateHypotheses(const RgbdFrame& frame, const HypothesisConfig& config = {});

}  // namespace nudge
