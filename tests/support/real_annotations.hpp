#pragma once
// Hand annotations of the real frames in ../shared/real, read off the colour images (viewed at
// 2x with a 20-px grid). Shared by every test that checks perception on real data.

#include <opencv2/core/types.hpp>
#include <vector>

namespace nudge::test {

/// A hand-annotated object or background patch of a real frame.
struct Annotation {
  const char* name;
  cv::Rect box;  ///< tight box of the object as seen in the colour image [px]
  /// False for a concave object whose centre lies lower than its rim: its core is expected to be
  /// rejected by the height filter (only a cue region on the rim can pass).
  bool core_higher = true;
};

struct AnnotatedFrame {
  const char* sample;  ///< folder under ../shared/real
  const char* name;    ///< frame prefix
  std::vector<Annotation> objects;
  std::vector<Annotation> background;  ///< table, floor or carpet patches
};

/// ucn_demo/000000 (RealSense): ten objects on a wooden table; the floor 0.75 m lower behind it
/// (top right). The white bowl is shallow and concave: its inside lies below its rim.
inline AnnotatedFrame ucnDemo0() {
  return {"ucn_demo",
          "000000",
          {{"mustard bottle", {255, 43, 61, 114}},
           {"blue cup", {172, 145, 63, 92}},
           {"drill", {310, 92, 112, 128}},
           {"cracker box", {415, 152, 173, 178}},
           {"white mug", {268, 209, 82, 81}},
           {"meat can", {26, 263, 94, 90}},
           {"shaker", {152, 230, 45, 67}},
           {"teal bowl", {165, 310, 137, 127}},
           {"white bowl", {358, 318, 128, 114}, false},
           {"soup can", {502, 317, 78, 93}}},
          {{"table left", {40, 60, 140, 80}},
           {"table front", {300, 440, 200, 40}},
           {"table front left", {60, 380, 100, 90}},
           {"floor behind the table", {450, 30, 190, 90}}}};
}

/// ucn_demo/000005: a coffee table with a bag and two food containers, the carpeted floor ~0.5 m
/// below all round.
inline AnnotatedFrame ucnDemo5() {
  return {"ucn_demo",
          "000005",
          {{"bag", {70, 55, 128, 73}},
           {"red container", {204, 70, 86, 110}},
           {"blue container", {342, 140, 208, 125}}},
          {{"table right", {400, 270, 120, 50}},
           {"table left", {60, 150, 130, 60}},
           {"floor bottom left", {0, 380, 70, 100}},
           {"floor top right", {480, 20, 160, 70}}}};
}

/// pcl_milk_cartoon/000000 (Kinect): three bottles/cartons standing on a carpet. The bottle cut
/// off at the bottom edge is nearer than the Kinect's minimum range and has no depth: left out.
inline AnnotatedFrame pclMilkCartoon() {
  return {"pcl_milk_cartoon",
          "000000",
          {{"detergent bottle", {95, 135, 100, 163}},
           {"milk carton", {233, 57, 92, 175}},
           {"bleach bottle", {400, 70, 97, 188}}},
          {{"carpet middle", {250, 300, 350, 80}}, {"carpet left", {20, 180, 60, 100}}}};
}

}  // namespace nudge::test
