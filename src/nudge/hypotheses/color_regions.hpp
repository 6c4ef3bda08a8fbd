#pragma once
// Single-coloured regions as initial object hypotheses (thesis §3.1.1): maximally stable colour
// regions (MSCR, Forssén 2007), the colour extension of MSER (Matas et al. 2002). Pixels are
// merged along colour edges of increasing chi-squared distance (an agglomerative "evolution");
// the regions that stay nearly unchanged over a range of that evolution are the stable ones.

#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

#include "nudge/hypotheses/image_region.hpp"

namespace nudge {

/// Which implementation of maximally stable colour regions findColorRegions() runs.
///
/// kNudge is the default because OpenCV 4.6's MSCR (cv::MSER on a CV_8UC3 image) loses stable
/// regions: (1) it records a region's stability margin only when that region, as the surviving
/// union-find root (chosen by rank, not size), absorbs another of >= 1 % of its size, so a region
/// absorbed into a larger-rank one (an object merging into the table) keeps margin 0 and is
/// dropped; (2) its thresholds (chi2(3) quantiles times the mean edge) stop below 5x the mean
/// edge, so stronger edges are never merged and regions bounded by them never finish evolving;
/// (3) it reports nothing below ~100 px whatever min_area says. Measured on 30 random scenes of a
/// 60x40 uniform patch on textured noise (downscale 2): best-region IoU >= 0.8 in 30/30 scenes with
/// kNudge, 5/30 with kOpenCv (edge_blur_size 0) and 0/30 (edge_blur_size 3). On 16 annotated
/// objects of three real frames (tests/hypotheses/height_filter_test.cpp) kNudge gives all 16 a
/// region that passes the height filter, kOpenCv 15.
enum class ColorRegionEngine {
  /// nudge's MSCR: Forssén's chi-squared edges and evolution, with the thresholds at the empirical
  /// quantiles of the edges (the same number of edges per step), MSER's stability rule on the
  /// resulting component tree, and every state kept until the end (no region is lost by
  /// absorption).
  kNudge,
  /// cv::MSER::detectRegions on the colour image (uses area_threshold and min_margin).
  kOpenCv,
};

/// Options of findColorRegions(). Pixel counts are given for a 640x480 image and scaled with the
/// image area (an image of 1280x960 uses 4x the count), so that one config serves any resolution.
struct ColorRegionConfig {
  ColorRegionEngine engine = ColorRegionEngine::kNudge;  ///< see ColorRegionEngine
  /// Smallest region [px at 640x480]. 400 px is about 20x20 px, ~3 cm at 0.8 m with fx ~ 600,
  /// the smallest thing worth a push; smaller single-coloured patches are letters and label
  /// details.
  int min_area_px = 400;
  /// Largest region [px at 640x480]. 46 000 px is 15 % of the image, more than the largest
  /// table-top object of ../shared/real covers (~40 000 px, the laptop of pcl_kinect_static);
  /// larger single-coloured regions are the table, floor or walls.
  int max_area_px = 46000;
  /// MSER's delta, in evolution steps: a state's variation is its relative area growth until
  /// `delta` steps later. 5 of max_evolution = 200 steps (2.5 % of the edges) is MSER's usual
  /// value (OpenCV's default); on three annotated real frames 10 loses the white bowl of
  /// ucn_demo/000000, and 3 gives ~40 % more regions without finding more objects. kNudge only
  /// (OpenCV's MSCR ignores it).
  int delta = 5;
  /// States whose variation exceeds this are not stable. 0.25 is MSER's usual value (OpenCV's
  /// default): on three annotated real frames 0.1 finds the same 16 objects with ~25 % fewer
  /// regions, 0.5 the same with ~15 % more. kNudge only (OpenCV's MSCR ignores it).
  double max_variation = 0.25;
  /// Of a stable region and the nearest stable region containing it whose areas differ by less
  /// than this fraction, only the more stable is kept; 0.2 (OpenCV's and Forssén's) removes
  /// near-identical nested regions early.
  double min_diversity = 0.2;
  /// Number of evolution steps; 200 is Forssén's and OpenCV's value. With kNudge each step merges
  /// 0.5 % of the edges, fine enough that delta = 5 steps is a short stretch of the evolution.
  int max_evolution = 200;
  /// kOpenCv only: a merge that grows a region by more than this factor restarts its stability
  /// measurement; OpenCV's (Forssén's) 1.01.
  double area_threshold = 1.01;
  /// kOpenCv only: regions whose stability margin (range of chi-squared distances on 0..255
  /// colours over which they persist) is below this are dropped; OpenCV's 0.003.
  double min_margin = 0.003;
  /// Aperture of the Gaussian blur applied to the colour-edge maps before the evolution [px at the
  /// MSCR resolution, odd, or 0 for none]. 0: the INTER_AREA shrink by `downscale` already
  /// averages sensor noise over 2x2 pixels, and any blur spreads each object's border edge inwards,
  /// so the border pixels join late and the region loses its rim (the mean best IoU of the 60x40
  /// test patch over 30 scenes drops from 0.95 to 0.81 with 3). OpenCV's default is 5 (for kOpenCv
  /// at downscale 2, 3 blurs about as much at full resolution).
  int edge_blur_size = 0;
  /// MSCR runs on the image shrunk by this factor (1, 2 or 4, INTER_AREA) and the regions are
  /// mapped back to full resolution (each pixel becomes its factor x factor block, so borders are
  /// quantized to `factor` px). At 640x480 on one core kNudge takes ~30 ms at 2 and ~135 ms at 1
  /// (bench/hypotheses_cues_bench.cpp), against a budget of 80 ms; both find a region on each of
  /// the 16 annotated real objects. 4 is faster still but quantizes borders to 4 px.
  int downscale = 2;
  /// Of two regions whose pixel sets overlap with intersection-over-union above this, only the
  /// larger is kept (applied after the diversity rule, at the MSCR resolution). Regions whose
  /// pixels differ by < 10 % are the same hypothesis for §3.2.
  double duplicate_iou = 0.9;

  /// Empty string if valid, otherwise a message naming field, value and constraint.
  std::string validate() const;
};

/// Maximally stable colour regions of a BGR image (§3.1.1), nested duplicates removed, sorted by
/// area (largest first). Pixels are full-resolution and distinct within a region. Deterministic.
/// Throws nudge::Error if `bgr` is empty or not CV_8UC3, or if the config is invalid. An image too
/// small to hold a region of min_area_px or smaller than 3x3 (e.g. 1x1) gives an empty result.
std::vector<ImageRegion> findColorRegions(const cv::Mat& bgr, const ColorRegionConfig& config = {});

/// Removes regions that repeat another one: of every pair with pixel IoU > max_iou the larger is
/// kept (equal areas: the earlier). Returns the survivors sorted by area, largest first.
/// Regions must hold distinct pixels with non-negative coordinates.
std::vector<ImageRegion> removeDuplicateRegions(std::vector<ImageRegion> regions, double max_iou);

}  // namespace nudge
