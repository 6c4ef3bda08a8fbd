#include "nudge/sim/textures.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "nudge/core/check.hpp"

namespace nudge::sim {

namespace {

constexpr int kMinSizePx = 16;
constexpr int kMaxSizePx = 8192;

void checkSize(int size_px, const char* what) {
  NUDGE_CHECK(size_px >= kMinSizePx && size_px <= kMaxSizePx, what, ": size_px = ", size_px,
              " must lie in [", kMinSizePx, ", ", kMaxSizePx, "]");
}

/// HSV (hue in degrees, s and v in [0, 1]) to a BGR float colour in [0, 1].
cv::Vec3f hsv(double h_deg, double s, double v) {
  double h = std::fmod(h_deg, 360.0);
  if (h < 0) h += 360.0;
  s = std::clamp(s, 0.0, 1.0);
  v = std::clamp(v, 0.0, 1.0);
  const double c = v * s;
  const double x = c * (1.0 - std::abs(std::fmod(h / 60.0, 2.0) - 1.0));
  const double m = v - c;
  double r = 0, g = 0, b = 0;
  if (h < 60) {
    r = c, g = x;
  } else if (h < 120) {
    r = x, g = c;
  } else if (h < 180) {
    g = c, b = x;
  } else if (h < 240) {
    g = x, b = c;
  } else if (h < 300) {
    r = x, b = c;
  } else {
    r = c, b = x;
  }
  return {static_cast<float>(b + m), static_cast<float>(g + m), static_cast<float>(r + m)};
}

cv::Vec3f mix(const cv::Vec3f& a, const cv::Vec3f& b, double t) {
  const auto tf = static_cast<float>(t);
  return a * (1.0f - tf) + b * tf;
}

cv::Vec3f scaled(const cv::Vec3f& c, double k) {
  const auto kf = static_cast<float>(k);
  return {std::min(1.0f, c[0] * kf), std::min(1.0f, c[1] * kf), std::min(1.0f, c[2] * kf)};
}

cv::Scalar toScalar(const cv::Vec3f& c) { return {c[0], c[1], c[2]}; }

/// One octave of anisotropic value noise in about [-1, 1]: a uniform random grid with cells of
/// cell_y × cell_x pixels, bicubically interpolated.
cv::Mat gridNoise(Rng& rng, int rows, int cols, double cell_y, double cell_x) {
  const int gh = std::max(2, static_cast<int>(std::ceil(rows / std::max(cell_y, 1.0))) + 2);
  const int gw = std::max(2, static_cast<int>(std::ceil(cols / std::max(cell_x, 1.0))) + 2);
  cv::Mat grid(gh, gw, CV_32F);
  for (int r = 0; r < gh; ++r) {
    auto* row = grid.ptr<float>(r);
    for (int c = 0; c < gw; ++c) row[c] = static_cast<float>(rng.uniform(-1.0, 1.0));
  }
  cv::Mat out;
  cv::resize(grid, out, cv::Size(cols, rows), 0, 0, cv::INTER_CUBIC);
  return out;
}

/// Multiplies every pixel of `img` (CV_32FC3) by (1 + gain * field), field CV_32F.
void modulate(cv::Mat& img, const cv::Mat& field, double gain) {
  const auto g = static_cast<float>(gain);
  for (int y = 0; y < img.rows; ++y) {
    auto* p = img.ptr<cv::Vec3f>(y);
    const auto* f = field.ptr<float>(y);
    for (int x = 0; x < img.cols; ++x) p[x] *= 1.0f + g * f[x];
  }
}

/// Float BGR in [0, 1] to 8-bit BGR, with a slight blur against aliasing of 1-px features.
cv::Mat finish(cv::Mat img, double blur_sigma_px) {
  if (blur_sigma_px > 0) cv::GaussianBlur(img, img, cv::Size(0, 0), blur_sigma_px);
  cv::Mat out;
  img.convertTo(out, CV_8UC3, 255.0);
  return out;
}

/// A plain-weave thread pattern in about [-1, 1]: 2-px threads alternately over and under, each
/// thread with its own brightness, as seen on cloth at table-top distances.
cv::Mat weave(Rng& rng, int n, double thread_px) {
  const int threads = static_cast<int>(std::ceil(n / thread_px)) + 1;
  std::vector<float> row_v(threads), col_v(threads);
  for (auto& v : row_v) v = static_cast<float>(rng.uniform(-1.0, 1.0));
  for (auto& v : col_v) v = static_cast<float>(rng.uniform(-1.0, 1.0));
  cv::Mat out(n, n, CV_32F);
  for (int y = 0; y < n; ++y) {
    auto* p = out.ptr<float>(y);
    const int ty = static_cast<int>(y / thread_px);
    for (int x = 0; x < n; ++x) {
      const int tx = static_cast<int>(x / thread_px);
      // Over-under: the weft shows where (tx + ty) is even, the warp elsewhere; the shown thread
      // is a bit brighter at its centre (0.35 offset between the two systems).
      p[x] = ((tx + ty) % 2 == 0) ? 0.6f * row_v[ty] + 0.35f : 0.6f * col_v[tx] - 0.35f;
    }
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// Table textures

cv::Mat woodTexture(Rng& rng, int n) {
  const double hue = rng.uniform(18, 36);  // oak to walnut
  const double sat = rng.uniform(0.35, 0.6);
  const double val = rng.uniform(0.5, 0.8);
  const cv::Vec3f early = hsv(hue, sat, val);
  // Late wood: darker by 18-28 %, the visible rings; keeps the grain's contrast modest.
  const cv::Vec3f late =
      hsv(hue + rng.uniform(-3, 3), std::min(1.0, sat * 1.15), val * rng.uniform(0.72, 0.82));
  const int planks = 3 + static_cast<int>(rng.index(4));
  struct Plank {
    int y0, y1;
    double period, phase, warp_amp, tone;
    int joint_x;
  };
  std::vector<Plank> ps;
  for (int p = 0; p < planks; ++p) {
    Plank k{};
    k.y0 = p * n / planks;
    k.y1 = (p + 1) * n / planks;
    k.period = n * rng.uniform(1.0 / 60, 1.0 / 25);  // ring spacing: 15-40 px at 1024 px
    k.phase = rng.uniform();
    k.warp_amp = rng.uniform(1.5, 4.0);  // rings wander 1.5-4 periods along a plank
    k.tone = rng.uniform(0.94, 1.06);    // boards differ by a few percent
    k.joint_x = static_cast<int>(rng.uniform(0.1, 0.9) * n);
    ps.push_back(k);
  }
  const cv::Mat warp = gridNoise(rng, n, n, n / 24.0, n / 3.0);  // long, wavy rings
  const cv::Mat streak = gridNoise(rng, n, n, 1.5, n / 12.0);    // fine grain along x
  const cv::Mat mottle = makeValueNoise(rng, n, n, n / 8.0, 2);  // uneven stain
  const int seam_px = std::max(1, n / 512);
  cv::Mat img(n, n, CV_32FC3);
  for (const auto& k : ps) {
    for (int y = k.y0; y < k.y1; ++y) {
      auto* p = img.ptr<cv::Vec3f>(y);
      const auto* w = warp.ptr<float>(y);
      const auto* s = streak.ptr<float>(y);
      const auto* m = mottle.ptr<float>(y);
      for (int x = 0; x < n; ++x) {
        const double t = (y - k.y0) / k.period + k.warp_amp * w[x] + k.phase;
        const double f = t - std::floor(t);
        const double ring = std::exp(-std::pow((f - 0.5) / 0.18, 2));
        double shade = k.tone * (1.0 + 0.05 * s[x] + 0.03 * m[x]);
        const bool seam = (y - k.y0) < seam_px || std::abs(x - k.joint_x) < seam_px;
        if (seam) shade *= 0.62;  // the dark gap between boards
        p[x] = scaled(mix(early, late, 0.55 * ring), shade);
      }
    }
  }
  return finish(img, 0.6);
}

cv::Mat ginghamTexture(Rng& rng, int n) {
  const cv::Vec3f white = hsv(rng.uniform(0, 360), 0.03, rng.uniform(0.86, 0.95));
  const cv::Vec3f colour =
      hsv(rng.uniform(0, 360), rng.uniform(0.5, 0.85), rng.uniform(0.45, 0.75));
  // Pastel: at most 55 % of the saturated colour, so the check has moderate contrast.
  const cv::Vec3f full = mix(white, colour, rng.uniform(0.35, 0.55));
  const double cell = n / rng.uniform(14, 26);  // 40-70 px checks at 1024 px
  const double off_x = rng.uniform(0, 2 * cell), off_y = rng.uniform(0, 2 * cell);
  const cv::Mat threads = weave(rng, n, std::max(1.0, n / 512.0));
  const cv::Mat fine = gridNoise(rng, n, n, 3, 3);
  cv::Mat img(n, n, CV_32FC3);
  for (int y = 0; y < n; ++y) {
    auto* p = img.ptr<cv::Vec3f>(y);
    const auto* t = threads.ptr<float>(y);
    const auto* f = fine.ptr<float>(y);
    const bool hb = std::fmod(y + off_y, 2 * cell) < cell;
    for (int x = 0; x < n; ++x) {
      const bool vb = std::fmod(x + off_x, 2 * cell) < cell;
      const int k = int{hb} + int{vb};
      const cv::Vec3f c = mix(white, full, 0.5 * k);
      p[x] = scaled(c, 1.0 + 0.035 * t[x] + 0.02 * f[x]);
    }
  }
  return finish(img, 0.6);
}

cv::Mat linenTexture(Rng& rng, int n) {
  static constexpr double kHues[] = {35, 40, 28, 90, 200, 20};  // oatmeal, sand, flax, sage, ...
  const double hue = kHues[rng.index(std::size(kHues))] + rng.uniform(-5, 5);
  const cv::Vec3f base = hsv(hue, rng.uniform(0.08, 0.25), rng.uniform(0.68, 0.86));
  const double thread_px = std::max(1.0, n / 400.0);  // ~2.5 px threads at 1024 px
  cv::Mat threads = weave(rng, n, thread_px);
  // Slubs: thicker, brighter stretches of single weft threads, typical of linen.
  const int slubs = 30 + static_cast<int>(rng.index(40));
  for (int i = 0; i < slubs; ++i) {
    const int y = static_cast<int>(rng.index(static_cast<std::uint64_t>(n)));
    const int x0 = static_cast<int>(rng.index(static_cast<std::uint64_t>(n)));
    const int len = static_cast<int>(n * rng.uniform(0.05, 0.2));
    const float delta = static_cast<float>(rng.uniform(0.8, 1.6)) * (rng.uniform() < 0.5 ? 1 : -1);
    const int h = std::max(1, static_cast<int>(thread_px));
    for (int yy = y; yy < std::min(n, y + h); ++yy) {
      auto* p = threads.ptr<float>(yy);
      for (int x = x0; x < std::min(n, x0 + len); ++x) p[x] += delta;
    }
  }
  const cv::Mat mottle = makeValueNoise(rng, n, n, n / 6.0, 2);
  cv::Mat img(n, n, CV_32FC3, cv::Scalar(base[0], base[1], base[2]));
  modulate(img, threads, 0.05);
  modulate(img, mottle, 0.025);
  return finish(img, 0.6);
}

cv::Mat speckledLaminateTexture(Rng& rng, int n) {
  const double hue = rng.uniform(0, 360);
  const double val = rng.uniform(0.7, 0.88);
  const cv::Vec3f base = hsv(hue, rng.uniform(0.03, 0.15), val);
  cv::Mat img(n, n, CV_32FC3, cv::Scalar(base[0], base[1], base[2]));
  modulate(img, makeValueNoise(rng, n, n, n / 10.0, 3), 0.025);
  modulate(img, gridNoise(rng, n, n, 2, 2), 0.015);
  // Dense speckles, ~3 % of the area each: dark, light and a few tinted flecks.
  const int count = n * n / 30;
  const double r_scale = n / 1024.0;
  const cv::Vec3f dark = hsv(hue, 0.1, val * 0.62);
  const cv::Vec3f light = hsv(hue, 0.03, std::min(1.0, val * 1.12));
  const cv::Vec3f tint = hsv(rng.uniform(0, 360), 0.35, val * 0.8);
  for (int i = 0; i < count; ++i) {
    const cv::Point c(static_cast<int>(rng.index(static_cast<std::uint64_t>(n))),
                      static_cast<int>(rng.index(static_cast<std::uint64_t>(n))));
    const int r = static_cast<int>(std::round(rng.uniform(0.0, 2.2) * r_scale));
    const double u = rng.uniform();
    const cv::Vec3f& col = u < 0.55 ? dark : (u < 0.9 ? light : tint);
    const cv::Vec3f shade = mix(base, col, rng.uniform(0.5, 1.0));
    cv::circle(img, c, r, toScalar(shade), cv::FILLED, cv::LINE_8);
  }
  return finish(img, 0.5);
}

cv::Mat stripedClothTexture(Rng& rng, int n) {
  const cv::Vec3f white = hsv(rng.uniform(0, 360), 0.04, rng.uniform(0.85, 0.94));
  const int num_colours = 2 + static_cast<int>(rng.index(3));
  const double hue0 = rng.uniform(0, 360);
  std::vector<cv::Vec3f> colours;
  for (int i = 0; i < num_colours; ++i) {
    const cv::Vec3f c =
        hsv(hue0 + i * rng.uniform(40, 140), rng.uniform(0.4, 0.8), rng.uniform(0.45, 0.8));
    colours.push_back(i == 0 ? white : mix(white, c, rng.uniform(0.35, 0.6)));
  }
  // One repeat of stripes (colour, width), 1/60 to 1/12 of the cloth wide, with thin accents.
  struct Stripe {
    cv::Vec3f colour;
    int width;
  };
  std::vector<Stripe> repeat;
  const int stripes = 3 + static_cast<int>(rng.index(4));
  for (int i = 0; i < stripes; ++i) {
    repeat.push_back({colours[static_cast<std::size_t>(i) % colours.size()],
                      std::max(2, static_cast<int>(n * rng.uniform(1.0 / 60, 1.0 / 12)))});
    if (rng.uniform() < 0.4) {
      repeat.push_back({scaled(colours.back(), 0.8), std::max(1, static_cast<int>(n / 300.0))});
    }
  }
  std::vector<cv::Vec3f> row_colour(static_cast<std::size_t>(n));
  for (int y = 0, i = 0; y < n; ++i) {
    const Stripe& s = repeat[static_cast<std::size_t>(i) % repeat.size()];
    for (int k = 0; k < s.width && y < n; ++k, ++y)
      row_colour[static_cast<std::size_t>(y)] = s.colour;
  }
  const cv::Mat threads = weave(rng, n, std::max(1.0, n / 512.0));
  const cv::Mat mottle = makeValueNoise(rng, n, n, n / 5.0, 2);
  cv::Mat img(n, n, CV_32FC3);
  for (int y = 0; y < n; ++y) {
    auto* p = img.ptr<cv::Vec3f>(y);
    const auto* t = threads.ptr<float>(y);
    const auto* m = mottle.ptr<float>(y);
    for (int x = 0; x < n; ++x) {
      p[x] = scaled(row_colour[static_cast<std::size_t>(y)], 1.0 + 0.04 * t[x] + 0.02 * m[x]);
    }
  }
  return finish(img, 0.6);
}

// ---------------------------------------------------------------------------------------------
// Background

cv::Vec3f saturatedColour(Rng& rng) {
  return hsv(rng.uniform(0, 360), rng.uniform(0.45, 0.95), rng.uniform(0.35, 0.95));
}

bool overlapsAny(const cv::Rect& r, const std::vector<cv::Rect>& taken, int margin) {
  const cv::Rect grown(r.x - margin, r.y - margin, r.width + 2 * margin, r.height + 2 * margin);
  return std::any_of(taken.begin(), taken.end(),
                     [&](const cv::Rect& t) { return (grown & t).area() > 0; });
}

void drawPoster(cv::Mat& img, const cv::Rect& r, Rng& rng, int n) {
  // Frame, then a two-colour gradient, then shapes and title bars.
  const cv::Vec3f frame =
      rng.uniform() < 0.5 ? hsv(0, 0, rng.uniform(0.05, 0.25)) : hsv(0, 0, rng.uniform(0.85, 0.97));
  cv::rectangle(img, r, toScalar(frame), cv::FILLED);
  const int border = std::max(1, static_cast<int>(n * rng.uniform(0.006, 0.014)));
  const cv::Rect in(r.x + border, r.y + border, r.width - 2 * border, r.height - 2 * border);
  if (in.width <= 2 || in.height <= 2) return;
  const cv::Vec3f c0 = saturatedColour(rng), c1 = saturatedColour(rng);
  const double angle = rng.uniform(0, 2 * M_PI);
  const double dx = std::cos(angle), dy = std::sin(angle);
  const double span = std::abs(dx) * in.width + std::abs(dy) * in.height;
  for (int y = in.y; y < in.y + in.height; ++y) {
    auto* p = img.ptr<cv::Vec3f>(y);
    for (int x = in.x; x < in.x + in.width; ++x) {
      const double t =
          ((x - in.x - 0.5 * in.width) * dx + (y - in.y - 0.5 * in.height) * dy) / span + 0.5;
      p[x] = mix(c0, c1, std::clamp(t, 0.0, 1.0));
    }
  }
  const int shapes = 2 + static_cast<int>(rng.index(5));
  for (int i = 0; i < shapes; ++i) {
    const cv::Point c(in.x + static_cast<int>(rng.uniform() * in.width),
                      in.y + static_cast<int>(rng.uniform() * in.height * 0.75));
    const int s = std::max(2, static_cast<int>(rng.uniform(0.08, 0.3) * in.width));
    const cv::Scalar col = toScalar(saturatedColour(rng));
    switch (rng.index(3)) {
      case 0:
        cv::circle(img(in), c - in.tl(), s / 2, col, cv::FILLED);
        break;
      case 1:
        cv::rectangle(img(in), cv::Rect(c - in.tl(), cv::Size(s, s * 2 / 3)), col, cv::FILLED);
        break;
      default: {
        const std::vector<cv::Point> tri = {c - in.tl(), c - in.tl() + cv::Point(s, 0),
                                            c - in.tl() + cv::Point(s / 2, -s)};
        cv::fillConvexPoly(img(in), tri, col);
      }
    }
  }
  const int bars = 1 + static_cast<int>(rng.index(4));
  const cv::Scalar ink =
      rng.uniform() < 0.5 ? cv::Scalar(0.1, 0.1, 0.1) : cv::Scalar(0.95, 0.95, 0.95);
  for (int i = 0; i < bars; ++i) {
    const int h = std::max(1, in.height / 40);
    const int y = in.y + in.height - (i + 2) * 3 * h;
    const int w = static_cast<int>(in.width * rng.uniform(0.3, 0.8));
    if (y > in.y) cv::rectangle(img, cv::Rect(in.x + in.width / 10, y, w, h), ink, cv::FILLED);
  }
}

void drawShelf(cv::Mat& img, const cv::Rect& board, Rng& rng, int n) {
  // Soft shadow below the board, the board, then books and boxes standing on it.
  const int shadow = std::max(2, n / 30);
  for (int y = board.y + board.height; y < std::min(img.rows, board.y + board.height + shadow);
       ++y) {
    const float k = 1.0f - 0.3f * (1.0f - static_cast<float>(y - board.y - board.height) / shadow);
    auto* p = img.ptr<cv::Vec3f>(y);
    for (int x = std::max(0, board.x); x < std::min(img.cols, board.x + board.width); ++x)
      p[x] *= k;
  }
  const cv::Vec3f wood = hsv(rng.uniform(18, 40), rng.uniform(0.2, 0.6), rng.uniform(0.3, 0.85));
  cv::rectangle(img, board, toScalar(wood), cv::FILLED);
  cv::rectangle(img, cv::Rect(board.x, board.y, board.width, std::max(1, board.height / 4)),
                toScalar(scaled(wood, 1.15)), cv::FILLED);
  for (int x = board.x + 2; x < board.x + board.width - 2;) {
    const bool box = rng.uniform() < 0.2;
    const int w = std::max(
        2, static_cast<int>(n * (box ? rng.uniform(0.04, 0.08) : rng.uniform(0.008, 0.025))));
    const int h = std::max(
        2, static_cast<int>(n * (box ? rng.uniform(0.03, 0.07) : rng.uniform(0.05, 0.13))));
    if (x + w > board.x + board.width - 2) break;
    if (rng.uniform() < 0.12) {  // a gap between groups of books
      x += w;
      continue;
    }
    const cv::Vec3f c = rng.uniform() < 0.6
                            ? saturatedColour(rng)
                            : hsv(rng.uniform(0, 360), rng.uniform(0, 0.3), rng.uniform(0.2, 0.9));
    const cv::Rect item(x, board.y - h, w, h);
    cv::rectangle(img, item, toScalar(c), cv::FILLED);
    if (!box && h > 8) {  // a light band on the spine, as titles are
      cv::rectangle(img, cv::Rect(x, board.y - h * 3 / 4, w, std::max(1, h / 10)),
                    toScalar(scaled(c, 1.4)), cv::FILLED);
    }
    x += w + static_cast<int>(rng.index(2));
  }
}

}  // namespace

cv::Mat makeValueNoise(Rng& rng, int rows, int cols, double cell_px, int octaves) {
  NUDGE_CHECK(rows > 0 && cols > 0, "makeValueNoise: size ", rows, "x", cols, " must be positive");
  NUDGE_CHECK(cell_px >= 1.0, "makeValueNoise: cell_px = ", cell_px, " must be >= 1");
  NUDGE_CHECK(octaves >= 1 && octaves <= 12, "makeValueNoise: octaves = ", octaves,
              " must lie in [1, 12]");
  cv::Mat sum = cv::Mat::zeros(rows, cols, CV_32F);
  double amp = 1.0, total = 0.0, cell = cell_px;
  for (int o = 0; o < octaves; ++o) {
    sum += gridNoise(rng, rows, cols, cell, cell) * amp;
    total += amp;
    amp *= 0.5;
    cell = std::max(1.0, cell * 0.5);
  }
  return sum / total;
}

cv::Mat makeTableTexture(TableTexture kind, Rng& rng, int size_px) {
  checkSize(size_px, "makeTableTexture");
  switch (kind) {
    case TableTexture::kWood:
      return woodTexture(rng, size_px);
    case TableTexture::kGingham:
      return ginghamTexture(rng, size_px);
    case TableTexture::kLinen:
      return linenTexture(rng, size_px);
    case TableTexture::kSpeckledLaminate:
      return speckledLaminateTexture(rng, size_px);
    case TableTexture::kStripedCloth:
      return stripedClothTexture(rng, size_px);
  }
  NUDGE_FAIL("makeTableTexture: unknown kind ", static_cast<int>(kind));
}

cv::Mat makeBackgroundTexture(Rng& rng, int size_px) {
  checkSize(size_px, "makeBackgroundTexture");
  const int n = size_px;
  // Painted wall: light, mostly muted colour.
  const cv::Vec3f wall = hsv(rng.uniform(0, 360), rng.uniform(0.05, 0.3), rng.uniform(0.62, 0.9));
  cv::Mat img(n, n, CV_32FC3, toScalar(wall));
  // Lighting: a vertical gradient (lamp above or window light below) and a horizontal falloff.
  const double g_top = rng.uniform(0.85, 1.1), g_bottom = rng.uniform(0.8, 1.05);
  const double cx = rng.uniform(0.2, 0.8) * n;
  for (int y = 0; y < n; ++y) {
    auto* p = img.ptr<cv::Vec3f>(y);
    const double gy = g_top + (g_bottom - g_top) * y / n;
    for (int x = 0; x < n; ++x) {
      const double dx = (x - cx) / n;
      p[x] = scaled(p[x], gy * (1.0 - 0.25 * dx * dx));
    }
  }
  modulate(img, makeValueNoise(rng, n, n, n / 20.0, 3), 0.03);  // plaster
  modulate(img, gridNoise(rng, n, n, 2.5, 2.5), 0.04);          // fine plaster grain, ±2-4 levels

  std::vector<cv::Rect> taken;
  const int floor_y = static_cast<int>(n * rng.uniform(0.86, 0.94));
  const auto place = [&](int w, int h, int y_lo, int y_hi) -> cv::Rect {
    for (int attempt = 0; attempt < 30; ++attempt) {
      const cv::Rect r(static_cast<int>(rng.uniform(0.02, 0.98) * n) - w / 2,
                       static_cast<int>(rng.uniform(y_lo, std::max(y_lo + 1, y_hi))), w, h);
      if (r.x < 0 || r.x + r.width > n || r.y < 0 || r.y + r.height > floor_y) continue;
      if (overlapsAny(r, taken, n / 60)) continue;
      taken.push_back(r);
      return r;
    }
    return {};
  };
  // Shelves with books and boxes (placed first: they need the most room).
  const int shelves = 1 + static_cast<int>(rng.index(2));
  for (int i = 0; i < shelves; ++i) {
    const int w = static_cast<int>(n * rng.uniform(0.3, 0.6));
    const int board_h = std::max(2, static_cast<int>(n * rng.uniform(0.015, 0.025)));
    const int items_h = static_cast<int>(n * 0.14);
    const cv::Rect r = place(w, items_h + board_h + n / 30, n / 3, static_cast<int>(n * 0.62));
    if (r.area() > 0) drawShelf(img, cv::Rect(r.x, r.y + items_h, w, board_h), rng, n);
  }
  // A window in some rooms: bright sky gradient behind a frame with cross bars.
  if (rng.uniform() < 0.4) {
    const cv::Rect r = place(static_cast<int>(n * rng.uniform(0.2, 0.3)),
                             static_cast<int>(n * rng.uniform(0.25, 0.35)), n / 20, n / 3);
    if (r.area() > 0) {
      const cv::Vec3f sky_top = hsv(rng.uniform(195, 220), rng.uniform(0.2, 0.45), 0.97);
      const cv::Vec3f sky_low = hsv(rng.uniform(30, 60), 0.08, 0.98);
      for (int y = r.y; y < r.y + r.height; ++y) {
        auto* p = img.ptr<cv::Vec3f>(y);
        for (int x = r.x; x < r.x + r.width; ++x)
          p[x] = mix(sky_top, sky_low, double(y - r.y) / r.height);
      }
      const cv::Scalar frame = toScalar(hsv(0, 0, rng.uniform(0.85, 0.97)));
      const int t = std::max(2, n / 100);
      cv::rectangle(img, r, frame, t);
      cv::rectangle(img, cv::Rect(r.x + r.width / 2 - t / 2, r.y, t, r.height), frame, cv::FILLED);
      cv::rectangle(img, cv::Rect(r.x, r.y + r.height / 2 - t / 2, r.width, t), frame, cv::FILLED);
    }
  }
  // Framed posters.
  const int posters = 2 + static_cast<int>(rng.index(3));
  for (int i = 0; i < posters; ++i) {
    const int w = static_cast<int>(n * rng.uniform(0.12, 0.26));
    const int h =
        static_cast<int>(w * (rng.uniform() < 0.7 ? rng.uniform(1.2, 1.5) : rng.uniform(0.6, 0.8)));
    const cv::Rect r = place(w, h, n / 30, n / 2);
    if (r.area() > 0) drawPoster(img, r, rng, n);
  }
  // Skirting board and floor.
  const cv::Vec3f skirting = hsv(0, 0, rng.uniform(0.8, 0.95));
  const int skirt_h = std::max(2, static_cast<int>(n * rng.uniform(0.025, 0.045)));
  cv::rectangle(img, cv::Rect(0, floor_y - skirt_h, n, skirt_h), toScalar(skirting), cv::FILLED);
  const cv::Vec3f floor = hsv(rng.uniform(20, 40), rng.uniform(0.1, 0.5), rng.uniform(0.3, 0.6));
  cv::rectangle(img, cv::Rect(0, floor_y, n, n - floor_y), toScalar(floor), cv::FILLED);
  cv::Mat floor_roi = img(cv::Rect(0, floor_y, n, n - floor_y));
  if (floor_roi.rows > 0) modulate(floor_roi, gridNoise(rng, floor_roi.rows, n, 3, n / 10.0), 0.06);
  return finish(img, 0.7);
}

}  // namespace nudge::sim
