#include "html_report.hpp"

#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "nudge/core/check.hpp"
#include "nudge/core/files.hpp"

namespace nudge::cli {
namespace fs = std::filesystem;

std::string htmlEscape(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  for (char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&#39;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string base64(const std::vector<unsigned char>& bytes) {
  static const char* const kAlphabet =
      "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  std::size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const unsigned v = (bytes[i] << 16) | (bytes[i + 1] << 8) | bytes[i + 2];
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += kAlphabet[(v >> 6) & 63];
    out += kAlphabet[v & 63];
  }
  if (i < bytes.size()) {
    const bool two = i + 1 < bytes.size();
    const unsigned v = (bytes[i] << 16) | (two ? bytes[i + 1] << 8 : 0);
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += two ? kAlphabet[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

std::optional<std::string> renderGnuplotSvg(const GnuplotFigure& figure, std::string* error) {
  char dir_template[] = "/tmp/nudge-plot-XXXXXX";
  if (::mkdtemp(dir_template) == nullptr) {
    *error = "no temporary directory for gnuplot";
    return std::nullopt;
  }
  const fs::path dir = dir_template;
  const fs::path script = dir / "plot.gp", svg = dir / "plot.svg", log = dir / "gnuplot.log";
  {
    std::ofstream s(script);
    s << "set terminal svg size " << figure.width << "," << figure.height
      << " fixed enhanced font 'Helvetica,12' background '#ffffff'\n"
      << "set output '" << svg.string() << "'\n";
    for (std::size_t k = 0; k < figure.data.size(); ++k)
      s << "$d" << k << " << EOD\n" << figure.data[k] << (figure.data[k].ends_with('\n') ? "" : "\n") << "EOD\n";
    s << "set border lw 1 lc rgb '#555555'\nset grid lc rgb '#dddddd'\nset key noopaque\n"
      << figure.script << "\nunset output\n";
  }
  const std::string command = "gnuplot '" + script.string() + "' > '" + log.string() + "' 2>&1";
  const int status = std::system(command.c_str());
  std::optional<std::string> out;
  if (status == 0 && fs::exists(svg) && fs::file_size(svg) > 0) {
    std::string text = readTextFile(svg);
    // The SVG goes inline: drop the XML prolog and DOCTYPE before <svg.
    if (const std::size_t at = text.find("<svg"); at != std::string::npos) text.erase(0, at);
    out = std::move(text);
  } else if (WIFEXITED(status) && WEXITSTATUS(status) == 127) {
    *error = "gnuplot not found (Debian package gnuplot-nox)";
  } else {
    std::string first_line = fs::exists(log) ? readTextFile(log) : std::string();
    if (const std::size_t nl = first_line.find('\n'); nl != std::string::npos) first_line.resize(nl);
    *error = "gnuplot failed: " + first_line;
  }
  std::error_code ec;
  fs::remove_all(dir, ec);
  return out;
}

HtmlReport::HtmlReport(std::string title) : title_(std::move(title)) {}

void HtmlReport::beginSection(const std::string& title, bool evaluation) {
  body_ << "<section" << (evaluation ? " class=\"evaluation\"" : "") << ">\n<h2>"
        << htmlEscape(title) << "</h2>\n";
  if (evaluation)
    body_ << "<p class=\"banner\">Evaluation against the simulator's ground truth: the robot "
             "never saw any of this.</p>\n";
}

void HtmlReport::endSection() { body_ << "</section>\n"; }

void HtmlReport::paragraph(const std::string& text) { body_ << "<p>" << htmlEscape(text) << "</p>\n"; }

void HtmlReport::html(const std::string& raw) { body_ << raw << "\n"; }

namespace {

std::string pngDataUri(const cv::Mat& image) {
  std::vector<unsigned char> png;
  NUDGE_CHECK(cv::imencode(".png", image, png), "report: PNG encoding failed");
  return "data:image/png;base64," + base64(png);
}

}  // namespace

void HtmlReport::image(const cv::Mat& bgr, const std::string& caption, int max_width_px) {
  if (bgr.empty()) return;
  ++images_;
  body_ << "<figure><img src=\"" << pngDataUri(bgr) << "\" alt=\"" << htmlEscape(caption)
        << "\" style=\"max-width:" << max_width_px << "px\"><figcaption>" << htmlEscape(caption)
        << "</figcaption></figure>\n";
}

void HtmlReport::imageRow(const std::vector<std::pair<cv::Mat, std::string>>& images,
                          int max_width_px) {
  body_ << "<div class=\"row\">\n";
  for (const auto& [img, caption] : images) image(img, caption, max_width_px);
  body_ << "</div>\n";
}

void HtmlReport::table(const std::vector<std::string>& header,
                       const std::vector<std::vector<std::string>>& rows) {
  body_ << "<table><thead><tr>";
  for (const std::string& h : header) body_ << "<th>" << htmlEscape(h) << "</th>";
  body_ << "</tr></thead><tbody>\n";
  for (const auto& row : rows) {
    body_ << "<tr>";
    for (const std::string& c : row) body_ << "<td>" << htmlEscape(c) << "</td>";
    body_ << "</tr>\n";
  }
  body_ << "</tbody></table>\n";
}

void HtmlReport::plot(const GnuplotFigure& figure, const std::string& caption) {
  std::string error;
  const std::optional<std::string> svg = renderGnuplotSvg(figure, &error);
  if (svg) {
    ++plots_;
    body_ << "<figure class=\"plot\">" << *svg << "<figcaption>" << htmlEscape(caption)
          << "</figcaption></figure>\n";
  } else {
    ++missing_plots_;
    body_ << "<p class=\"missing\">Plot \"" << htmlEscape(caption)
          << "\" not drawn: " << htmlEscape(error) << "</p>\n";
  }
}

void HtmlReport::write(const fs::path& file) const {
  writeAtomically(file, [&](const fs::path& tmp) {
    std::ofstream f(tmp, std::ios::binary);
    NUDGE_CHECK(f.good(), tmp.string(), ": cannot open for writing");
    f << "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>"
      << htmlEscape(title_) << "</title>\n<style>\n"
      << "body{font-family:Helvetica,Arial,sans-serif;margin:24px auto;max-width:1320px;"
         "color:#222;line-height:1.4}\n"
         "h1{font-size:1.6em}h2{font-size:1.25em;border-bottom:1px solid #ccc;padding-bottom:4px}\n"
         "section{margin:28px 0}\n"
         "section.evaluation{background:#fff8e6;border:1px solid #e0b84a;padding:4px 16px}\n"
         ".banner{font-weight:bold;color:#8a5a00}\n"
         "figure{display:inline-block;margin:6px 10px 6px 0;vertical-align:top}\n"
         "figure img{display:block;width:100%;height:auto;border:1px solid #ccc}\n"
         "figcaption{font-size:.85em;color:#555;max-width:640px}\n"
         ".row{display:flex;flex-wrap:wrap;gap:8px}\n"
         "table{border-collapse:collapse;margin:8px 0}"
         "td,th{border:1px solid #ccc;padding:3px 8px;text-align:left;font-size:.9em}"
         "th{background:#f0f0f0}\n"
         ".ok{color:#137a13;font-weight:bold}.fail{color:#b00020;font-weight:bold}\n"
         ".missing{color:#b00020}\n"
      << "</style>\n</head>\n<body>\n<h1>" << htmlEscape(title_) << "</h1>\n"
      << body_.str() << "</body>\n</html>\n";
    NUDGE_CHECK(f.good(), tmp.string(), ": write failed");
  });
}

}  // namespace nudge::cli
