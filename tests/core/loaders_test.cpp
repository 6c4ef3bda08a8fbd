// Loader hardening found by the fuzzers (fuzz/regressions/): every case must end in one
// nudge::Error naming the file — never another exception type, undefined behaviour or a
// gigabyte allocation.

#include <gtest/gtest.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <tuple>
#include <vector>
#include <unistd.h>

#include "nudge/core/check.hpp"
#include "nudge/core/frame_io.hpp"
#include "nudge/core/image_io.hpp"
#include "nudge/core/json_io.hpp"

namespace nudge {
namespace {
namespace fs = std::filesystem;

class LoadersTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("nudge-loaders-" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path write(const std::string& name, const std::string& bytes) {
    const fs::path p = dir_ / name;
    std::ofstream(p, std::ios::binary) << bytes;
    return p;
  }
  /// The message of the nudge::Error `f` throws ("" if it throws none).
  template <typename F>
  static std::string errorOf(F f) {
    try {
      f();
    } catch (const Error& e) {
      return e.what();
    }
    return "";
  }
  fs::path dir_;
};

TEST_F(LoadersTest, JsonNumberBeyondDoubleIsAnErrorNamingTheFile) {
  const fs::path f = write("big.json", R"({"fx": 1e400})");
  const std::string e = errorOf([&] { readJsonFile(f); });
  EXPECT_NE(e.find(f.string()), std::string::npos) << e;
  EXPECT_NE(e.find("out of range"), std::string::npos) << e;
}

TEST_F(LoadersTest, IntegerFieldsRejectFloatsAndOutOfRangeIntegers) {
  const fs::path f = dir_ / "x.json";
  for (const char* text : {R"({"n": 1e30})", R"({"n": 4294967298})", R"({"n": -4294967298})",
                           R"({"n": 18446744073709551615})", R"({"n": 2.5})"}) {
    SCOPED_TRACE(text);
    const Json j = Json::parse(text);
    const std::string e = errorOf([&] { jsonField<int>(j, "n", f); });
    EXPECT_NE(e.find("x.json: field 'n'"), std::string::npos) << e;
  }
  EXPECT_EQ(jsonField<int>(Json::parse(R"({"n": -7})"), "n", f), -7);
  EXPECT_EQ(jsonField<std::uint64_t>(Json::parse(R"({"n": 18446744073709551615})"), "n", f),
            18446744073709551615ull);
}

TEST_F(LoadersTest, PngClaimingAHugeSizeIsRejectedBeforeDecoding) {
  // Signature, then an IHDR chunk claiming 30000 x 30000 RGB, and nothing else (69-byte class).
  std::string png("\x89PNG\r\n\x1a\n", 8);
  png += std::string("\0\0\0\x0dIHDR", 8);
  png += std::string("\0\0\x75\x30\0\0\x75\x30\x08\x02\0\0\0", 13);
  png += std::string("\0\0\0\0", 4);
  const fs::path f = write("huge.png", png);
  const std::string e = errorOf([&] { readColorPng(f); });
  EXPECT_NE(e.find(f.string()), std::string::npos) << e;
  EXPECT_NE(e.find("30000x30000"), std::string::npos) << e;
}

TEST_F(LoadersTest, PngWithinTheSideLimitButTooManyBytesIsRejectedBeforeDecoding) {
  // 16000 x 16000 at 16-bit RGBA: each side is accepted, the 1.9 GiB it decodes to is not (the
  // fuzzer's out-of-memory case). The same size at 8-bit grey (244 MiB) passes the header check.
  auto header = [](char bit_depth, char colour_type) {
    std::string png("\x89PNG\r\n\x1a\n", 8);
    png += std::string("\0\0\0\x0dIHDR", 8);
    png += std::string("\0\0\x3e\x80\0\0\x3e\x80", 8);
    png += std::string{bit_depth, colour_type, '\0', '\0', '\0'};
    png += std::string("\0\0\0\0", 4);
    return png;
  };
  const fs::path big = write("rgba16.png", header(16, 6));
  const std::string e = errorOf([&] { readColorPng(big); });
  EXPECT_NE(e.find(big.string()), std::string::npos) << e;
  EXPECT_NE(e.find("16000x16000 would decode to 1953 MiB"), std::string::npos) << e;
  const fs::path grey = write("grey8.png", header(8, 0));
  const std::string g = errorOf([&] { readU16Png(grey); });
  EXPECT_EQ(g.find("would decode"), std::string::npos) << g;
  EXPECT_NE(g.find(grey.string()), std::string::npos) << g;
}

TEST_F(LoadersTest, PngChunksAreCheckedBeforeDecoding) {
  // A valid 4 x 3 PNG, then three broken copies: an animation chunk after IHDR (the fuzzer's
  // out-of-memory case inside libpng), a chunk running past the end, and no IEND.
  std::vector<uchar> ok;
  ASSERT_TRUE(cv::imencode(".png", cv::Mat(3, 4, CV_8UC3, cv::Scalar(1, 2, 3)), ok));
  const std::string good(ok.begin(), ok.end());
  ASSERT_EQ(readColorPng(write("good.png", good)).cols, 4);
  const std::size_t after_ihdr = 8 + 12 + 13;
  std::string fctl = std::string("\0\0\0\x1a", 4) + "fcTL" + std::string(26 + 4, '\0');
  const std::string animated = good.substr(0, after_ihdr) + fctl + good.substr(after_ihdr);
  std::string overrun = good;
  overrun[after_ihdr] = '\x7f';  // the chunk after IHDR claims 2 GB
  const std::string no_iend = good.substr(0, good.size() - 12);
  for (const auto& [name, bytes, message] :
       {std::tuple{"animated.png", animated, "animated PNG (fcTL chunk) not supported"},
        std::tuple{"overrun.png", overrun, "truncated PNG (IDAT chunk of 2130706459 bytes at byte 33"},
        std::tuple{"no_iend.png", no_iend, "truncated PNG (no IEND chunk)"}}) {
    SCOPED_TRACE(name);
    const fs::path f = write(name, bytes);
    const std::string e = errorOf([&] { readColorPng(f); });
    EXPECT_NE(e.find(f.string() + ": " + message), std::string::npos) << e;
  }
}

TEST_F(LoadersTest, NonPngImageUnderAPngNameIsRejected) {
  cv::Mat img(8, 8, CV_8UC3, cv::Scalar(10, 20, 30));
  const fs::path jpg = dir_ / "real.jpg";
  cv::imwrite(jpg.string(), img);
  const fs::path f = dir_ / "color.png";
  fs::copy_file(jpg, f);
  const std::string e = errorOf([&] { readColorPng(f); });
  EXPECT_NE(e.find("not a PNG"), std::string::npos) << e;
  // A real PNG still loads.
  writePng(dir_ / "ok.png", img);
  EXPECT_EQ(readColorPng(dir_ / "ok.png").cols, 8);
}

TEST_F(LoadersTest, FramePosesWithANonStringFrameNameAreSkippedNotThrown) {
  // A valid frame, plus a frame_poses.json whose entry names its frame with a number.
  RgbdFrame frame;
  frame.camera.width = 8;
  frame.camera.height = 6;
  frame.camera.fx = frame.camera.fy = 10;
  frame.camera.cx = 4;
  frame.camera.cy = 3;
  frame.color = cv::Mat(6, 8, CV_8UC3, cv::Scalar(1, 2, 3));
  frame.depth_m = cv::Mat(6, 8, CV_32FC1, cv::Scalar(1.0f));
  saveFrame(frame, dir_);
  fs::rename(dir_ / "color.png", dir_ / "000001-color.png");  // the sequence layout
  fs::rename(dir_ / "depth.png", dir_ / "000001-depth.png");
  write("frame_poses.json", R"({"frames":[{"frame":0}]})");
  const std::string e = errorOf([&] { loadFrame(dir_, "000001"); });
  EXPECT_EQ(e, "");  // no pose for this frame: the camera.json pose stands
}

}  // namespace
}  // namespace nudge
