#pragma once
// A self-contained HTML report: images are embedded as PNG data URIs and plots as inline SVG
// drawn by gnuplot (Debian's gnuplot-nox), so the page opens from disk with no network and no
// files beside it. Used by `nudge demo`.

#include <filesystem>
#include <opencv2/core/mat.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

namespace nudge::cli {

/// `text` with &, <, >, " and ' escaped for HTML.
std::string htmlEscape(const std::string& text);

/// RFC 4648 base64 of `bytes`.
std::string base64(const std::vector<unsigned char>& bytes);

/// One gnuplot figure: `data` are inline data blocks ($d0, $d1, ... in the script; each one line
/// per record, whitespace-separated columns), `script` the plot commands using them. The
/// terminal (SVG, width x height px) and output are set here.
struct GnuplotFigure {
  std::vector<std::string> data;
  std::string script;
  int width = 640;
  int height = 300;
};

/// Runs gnuplot on `figure` and returns the SVG, or nullopt with `*error` set when gnuplot is
/// missing or fails (the report then says so instead of showing the plot).
std::optional<std::string> renderGnuplotSvg(const GnuplotFigure& figure, std::string* error);

/// The page under construction.
class HtmlReport {
 public:
  explicit HtmlReport(std::string title);

  /// A section with a heading; `evaluation` marks it as ground-truth evaluation (a banner says
  /// the robot never saw it).
  void beginSection(const std::string& title, bool evaluation = false);
  void endSection();
  void paragraph(const std::string& text);  ///< escaped
  void html(const std::string& raw);        ///< inserted as is
  /// A PNG of `bgr` (CV_8UC3 or CV_8UC1) with a caption; displayed at most max_width_px wide.
  void image(const cv::Mat& bgr, const std::string& caption, int max_width_px = 640);
  /// Several images in one row.
  void imageRow(const std::vector<std::pair<cv::Mat, std::string>>& images, int max_width_px = 420);
  /// A table; cells are escaped.
  void table(const std::vector<std::string>& header,
             const std::vector<std::vector<std::string>>& rows);
  /// A plot with a caption; a note in its place if gnuplot is unavailable.
  void plot(const GnuplotFigure& figure, const std::string& caption);

  int images() const { return images_; }
  int plots() const { return plots_; }
  int missingPlots() const { return missing_plots_; }

  /// Writes the page atomically.
  void write(const std::filesystem::path& file) const;

 private:
  std::string title_;
  std::ostringstream body_;
  int images_ = 0, plots_ = 0, missing_plots_ = 0;
};

}  // namespace nudge::cli
