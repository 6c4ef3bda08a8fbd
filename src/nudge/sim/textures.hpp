#pragma once
// Procedural environment textures for the simulated world: table tops and the room behind them.
//
// Table textures carry fine texture everywhere (a few pixels to a few tens of pixels in period)
// so that stereo matching and optical flow find structure on the table, but with modest
// contrast (a few percent to about 15 % of the mean brightness), so that objects, which are
// saturated and high-contrast, stand out for colour segmentation. The background is a wall
// with posters, shelves and gradients, never a plain void.
//
// Everything is drawn from the given nudge::Rng with explicit formulas, so the same generator
// state gives the same image bytes (OpenCV's resize, blur and drawing are deterministic).

#include <opencv2/core/mat.hpp>

#include "nudge/core/rng.hpp"

namespace nudge::sim {

/// The table-top materials makeTableTexture can draw.
enum class TableTexture {
  kWood,              ///< planks with warped growth rings and fine grain streaks
  kGingham,           ///< two-tone checked cloth with a visible weave
  kLinen,             ///< plain-weave linen: per-thread brightness jitter and slubs
  kSpeckledLaminate,  ///< light laminate with dense small speckles
  kStripedCloth,      ///< woven cloth with pastel stripes of varying width
};

/// A square table texture of `kind`, BGR CV_8UC3, `size_px`² pixels (16 ≤ size_px ≤ 8192).
/// Colours, scales and phases are drawn from `rng`; the image tiles nothing and assumes it is
/// stretched over a table about 1 m across. Throws nudge::Error on an invalid size.
cv::Mat makeTableTexture(TableTexture kind, Rng& rng, int size_px = 1024);

/// A square wall texture, BGR CV_8UC3: a painted wall with a lighting gradient and plaster
/// noise, a skirting band, framed posters, shelves with books and boxes, sometimes a window.
/// Throws nudge::Error on an invalid size (16 ≤ size_px ≤ 8192).
cv::Mat makeBackgroundTexture(Rng& rng, int size_px = 1024);

/// Smooth fractal value noise, CV_32F, `rows` × `cols`, roughly zero-mean in [-1, 1]: `octaves`
/// layers of bicubically interpolated uniform random grids, the first with cells of
/// `cell_px` × `cell_px` pixels, each next one with half the cell size and half the amplitude.
/// Shared by the table, wall and object textures.
cv::Mat makeValueNoise(Rng& rng, int rows, int cols, double cell_px, int octaves = 1);

}  // namespace nudge::sim
