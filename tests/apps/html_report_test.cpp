// The self-contained report page of `nudge demo` (apps/nudge/html_report.hpp): escaping, base64
// against RFC 4648's test vectors, gnuplot's SVG and its failure, and the written page.

#include "html_report.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <opencv2/imgcodecs.hpp>

#include "nudge/core/files.hpp"

namespace nudge::cli {
namespace {

TEST(HtmlEscape, EscapesTheFiveSpecialCharacters) {
  EXPECT_EQ(htmlEscape("a<b>&\"c'"), "a&lt;b&gt;&amp;&quot;c&#39;");
  EXPECT_EQ(htmlEscape("plain"), "plain");
}

TEST(Base64, MatchesRfc4648TestVectors) {
  const auto b = [](const std::string& s) { return base64({s.begin(), s.end()}); };
  EXPECT_EQ(b(""), "");
  EXPECT_EQ(b("f"), "Zg==");
  EXPECT_EQ(b("fo"), "Zm8=");
  EXPECT_EQ(b("foo"), "Zm9v");
  EXPECT_EQ(b("foob"), "Zm9vYg==");
  EXPECT_EQ(b("fooba"), "Zm9vYmE=");
  EXPECT_EQ(b("foobar"), "Zm9vYmFy");
  EXPECT_EQ(base64({0xff, 0xfe, 0xfd}), "//79");
}

TEST(RenderGnuplotSvg, DrawsAPlotAndReportsAFailure) {
  std::string error;
  const auto svg = renderGnuplotSvg({{"1 2\n2 4\n3 1\n"}, "plot $d0 using 1:2 with lines notitle", 400, 200}, &error);
  ASSERT_TRUE(svg.has_value()) << error;  // CI installs gnuplot-nox (scripts/install-deps.sh)
  EXPECT_EQ(svg->rfind("<svg", 0), 0u);
  EXPECT_NE(svg->find("</svg>"), std::string::npos);
  const auto bad = renderGnuplotSvg({{}, "plot $nothing using 1:2", 400, 200}, &error);
  EXPECT_FALSE(bad.has_value());
  EXPECT_EQ(error.rfind("gnuplot failed", 0), 0u) << error;
}

TEST(HtmlReport, WritesOnePageWithTheImageEmbedded) {
  HtmlReport page("A <test> report");
  page.beginSection("Evaluation", true);
  page.image(cv::Mat(8, 12, CV_8UC3, cv::Scalar(10, 20, 30)), "a & b");
  page.table({"k", "v"}, {{"x", "<1>"}});
  page.endSection();
  EXPECT_EQ(page.images(), 1);
  const std::filesystem::path file =
      std::filesystem::temp_directory_path() / ("html_report_test_" + std::to_string(::getpid()) + ".html");
  page.write(file);
  const std::string html = readTextFile(file);
  std::filesystem::remove(file);
  EXPECT_EQ(html.rfind("<!DOCTYPE html>", 0), 0u);
  EXPECT_NE(html.find("<title>A &lt;test&gt; report</title>"), std::string::npos);
  EXPECT_NE(html.find("the robot never saw any of this"), std::string::npos);
  EXPECT_NE(html.find("<td>&lt;1&gt;</td>"), std::string::npos);
  // The image decodes back to itself.
  const std::string key = "data:image/png;base64,";
  const std::size_t at = html.find(key);
  ASSERT_NE(at, std::string::npos);
  const std::size_t end = html.find('"', at);
  const std::string b64 = html.substr(at + key.size(), end - at - key.size());
  std::vector<unsigned char> bytes;
  const std::string alphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  unsigned buf = 0;
  int bits = 0;
  for (char c : b64) {
    if (c == '=') break;
    buf = (buf << 6) | static_cast<unsigned>(alphabet.find(c));
    bits += 6;
    if (bits >= 8) {
      bits -= 8;
      bytes.push_back(static_cast<unsigned char>((buf >> bits) & 0xff));
    }
  }
  const cv::Mat back = cv::imdecode(bytes, cv::IMREAD_COLOR);
  ASSERT_EQ(back.size(), cv::Size(12, 8));
  EXPECT_EQ(back.at<cv::Vec3b>(4, 6), cv::Vec3b(10, 20, 30));
}

}  // namespace
}  // namespace nudge::cli
