#pragma once
// Changed image regions after a push (thesis §3.3.1). Before the push the camera records n = 5
// frames; per pixel the detector keeps the mean and covariance of its colour, and after the push a
// pixel is "changed" when its new value is improbable under that Gaussian.
//
// Choices where the thesis is silent or loose (each is a field of ChangeDetectorConfig):
// - Hue and saturation are represented as the chroma vector (s cos h, s sin h): hue's
//   circularity handled without unwrapping, so hues 359 deg and 1 deg are neighbours, and a
//   low-saturation pixel whose hue jitters wildly sits near the origin instead of spreading over
//   the whole hue range. It is computed without trigonometry from the opponent colours,
//   (R - (G + B) / 2, (sqrt(3) / 2) (G - B)) / max(R, G, B): h is the circular hue and s the
//   opponent chroma over the value V = max(R, G, B), which like HSV's saturation does not change
//   when the illumination brightens or dims (within 13 % of HSV's hexagonal (max - min) / max).
// - The thesis flags a pixel when the Gaussian *density* P_i(x) is below 0.5. A density is not a
//   probability (its value depends on the units and on det(Sigma); with per-pixel covariances of
//   ~1e-3 it is ~100 almost everywhere), so nudge uses the equivalent test that has a meaning: the
//   squared Mahalanobis distance against the chi-square quantile for a chosen false-alarm
//   probability (2 dof for the chroma vector, 1 dof for brightness; depth uses a k-sigma bound).
// - Five samples give a poor covariance and a pixel that happens to be identical in all of them
//   gives a singular one, so every covariance gets a floor (the sensor's noise) added.
// - Where hue is undefined in the background or in the new frame (dark: V < min_value; grey:
//   s < min_saturation), brightness V is tested (1-D Gaussian). The chroma test runs wherever
//   neither image is dark, so a grey pixel that turned coloured is caught as well; a pixel that is
//   coloured in both is tested on chroma alone, which keeps it blind to illumination changes.
// - Optionally depth too: where background and new frame have valid depth, a depth change beyond
//   depth_k_sigma standard deviations is a change (catches an object replaced by one of the same
//   colour). On by default: it is cheap and RGB-D frames have the depth anyway.
// - Morphological opening then closing cleans the mask (§3.3.1 "spurious pixels ... removed and
//   contiguous changed image regions are closed").

#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

#include "nudge/core/rgbd_frame.hpp"
#include "nudge/hypotheses/image_region.hpp"

namespace nudge {

/// Options of ChangeDetector. Colour values are on the [0, 1] scale (8-bit / 255).
struct ChangeDetectorConfig {
  /// Background frames required before detect() may be called. The thesis records 5 (§3.3.1);
  /// 2 is the least that gives any spread, and the covariance floors below make up for few frames.
  int min_background_frames = 2;
  /// Probability that an unchanged pixel whose noise matches the model is flagged by one test.
  /// 1e-3 gives the chi-square bounds 13.82 (2 dof, chroma) and 10.83 (1 dof, brightness):
  /// ~300 false pixels per 640x480 frame before the opening removes nearly all of them (isolated).
  double false_alarm_probability = 1e-3;
  /// Standard deviation added (as variance) to each chroma component's covariance diagonal. A
  /// chroma component has noise ~1.22 sigma_rgb / max(R, G, B): 0.021 for the sensor model's
  /// 2.2 levels at mid-grey, 0.041 at V = 0.35 on a real Kinect with ~3 levels. 0.04 keeps a static
  /// pixel below the bound, while a hue change of 30 deg at s = 0.5 (distance 0.26) is still
  /// ~4.6 sigma per component, above the bound's 3.7.
  double chroma_sigma_floor = 0.04;
  /// Standard deviation added (as variance) to the brightness variance: 0.02 = 5 levels, which
  /// covers pixel noise (~2.5 levels) plus auto-exposure flicker (0.5 %, §sensors) and the small
  /// resampling error of frames warped to a common view.
  double value_sigma_floor = 0.02;
  /// Hue is undefined below this saturation (grey pixels): 0.15 is ~4 sigma of the saturation
  /// noise of a grey mid-bright pixel, so a grey pixel is not mistaken for a coloured one.
  double min_saturation = 0.15;
  /// Hue and saturation are undefined below this value V (dark pixels): at V = 0.15 (38 levels)
  /// the saturation noise alone is ~0.1, too large to tell colours apart.
  double min_value = 0.15;
  /// Test depth where it is valid in every background frame and in the new frame.
  bool use_depth = true;
  /// Depth change threshold in standard deviations; 4 rather than the 3.3 of the false-alarm
  /// probability because depth quantization and edge jitter give heavier tails than a Gaussian.
  double depth_k_sigma = 4.0;
  /// Depth standard deviation floor at 1 m [m], growing with z^2 (structured-light axial noise
  /// plus quantization, Kinect v1: ~1.5 mm noise and 2.8 mm steps at 1 m).
  double depth_sigma_m_at_1m = 0.003;
  /// Side of the elliptic opening kernel [px]: 5 removes changed specks narrower than 5 px (noise,
  /// edge pixels of a slightly misregistered view) yet keeps a 3 cm object at 1 m (~16 px).
  int open_kernel_px = 5;
  /// Side of the elliptic closing kernel [px]: 11 bridges gaps of up to ~10 px inside a moved
  /// object (specular spots, pixels whose colour happened to match), ~2 cm at 1 m.
  int close_kernel_px = 11;
  /// The scene counts as changed when at least this fraction of the compared pixels changed:
  /// 0.002 = ~600 px at 640x480, a 25x25 px blob, a 3 cm object at 80 cm (§3.3.1 "if the whole
  /// scene is unchanged, the push obviously failed").
  double min_changed_fraction = 0.002;
  /// Connected changed regions smaller than this are not reported in ChangeResult::regions [px]:
  /// 100 px is a 10x10 blob, below any object the thesis pushes.
  int min_region_area_px = 100;

  /// Empty string if valid, otherwise a message naming field, value and constraint.
  std::string validate() const;
};

/// Outcome of ChangeDetector::detect().
struct ChangeResult {
  cv::Mat changed;                ///< CV_8UC1, 255 where the scene changed, else 0
  double changed_fraction = 0.0;  ///< changed pixels / compared pixels, after clean-up
  bool scene_changed = false;     ///< changed_fraction >= config.min_changed_fraction
  /// Connected changed regions of at least min_region_area_px, largest first (§3.3.1: the
  /// clusters that become new hypotheses).
  std::vector<ImageRegion> regions;
  int num_compared = 0;  ///< pixels tested (inside the compare mask)
  std::string message;   ///< one-line summary of the result
};

/// Per-pixel background model of §3.3.1, stateful across calls: add the frames recorded before
/// the push, then test the frame after it. Not thread-safe for concurrent addBackground();
/// detect() is const and may be called from several threads.
class ChangeDetector {
 public:
  /// Throws nudge::Error if `config` is invalid.
  explicit ChangeDetector(const ChangeDetectorConfig& config = {});

  /// Adds one frame recorded before the push (n = 5 in §3.3.1). All frames must have the size of
  /// the first; throws nudge::Error otherwise or if the frame is invalid.
  void addBackground(const RgbdFrame& frame);
  /// Forgets all background frames (keeps the buffers for the next background of the same size).
  void reset();
  /// Background frames added so far.
  int numBackgroundFrames() const { return num_frames_; }

  /// Tests every pixel of `after` against the background model. `compare_mask` (CV_8UC1, the
  /// image size, non-zero = compare) restricts the test, e.g. to pixels a warp to a common view
  /// could fill; pixels outside it count as unchanged; empty = compare all. Throws nudge::Error
  /// with fewer than min_background_frames frames or a frame/mask of another size.
  ChangeResult detect(const RgbdFrame& after, const cv::Mat& compare_mask = cv::Mat()) const;

  const ChangeDetectorConfig& config() const { return config_; }  ///< the options in use

 private:
  ChangeDetectorConfig config_;
  int num_frames_ = 0;
  cv::Size size_;
  // Running sums per pixel (CV_64F): chroma a, b and their products, saturation, value,
  // depth (only frames where it is valid) and the count of valid depths.
  cv::Mat sum_a_, sum_b_, sum_aa_, sum_ab_, sum_bb_, sum_s_, sum_v_, sum_vv_;
  cv::Mat sum_z_, sum_zz_, count_z_;
};

/// Fraction of `region`'s pixels that `changed` (CV_8UC1) flags; pixels outside the image count
/// as unchanged, an empty region gives 0. §3.3.1: a hypothesis with more than half of its pixels
/// in a changed part of the scene has probably moved and is relocalized; the others are dropped.
double changedFractionOf(const cv::Mat& changed, const ImageRegion& region);

/// Connected regions (8-connectivity) of a CV_8UC1 mask with at least `min_area_px` pixels,
/// largest first (ties by position). Used for ChangeResult::regions.
std::vector<ImageRegion> connectedRegions(const cv::Mat& mask, int min_area_px);

}  // namespace nudge
